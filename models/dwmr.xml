<!--
  dwmr: the two-wheel differential-drive laboratory prototype of Section 5.1 of the paper
  (discrete-time WMR path tracking), for MuJoCo 4.0.1+.

  Frames: the chassis body frame has its origin at the axle centre (the point whose pose the
  controller tracks), x forward (towards the castors), y to the left, z up.
  Every number here is listed with its source in models/README.md. Units: SI (m, kg, s, N, V).
-->
<mujoco model="dwmr">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="dwmr">
      <geom contype="0" conaffinity="0" group="2" density="0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="1" group="3"/>
        <default class="wheel_collision">
          <!-- condim 3: sliding friction only; no torsional or rolling friction. -->
          <geom type="ellipsoid" condim="3" friction="1 0.005 0.0001" solref="0.005 1"
                solimp="0.95 0.99 0.001"/>
        </default>
        <default class="castor_collision">
          <!-- frictionless ball: condim 1 and priority 1 so the floor's friction is not used -->
          <geom type="sphere" condim="1" priority="1" solref="0.005 1" solimp="0.95 0.99 0.001"/>
        </default>
      </default>
      <!-- gearbox friction referred to the wheel: viscous (damping) + dry (frictionloss, here
           its Coulomb level 0.06; the dwmr plant raises it per tick towards the breakaway level
           0.09 at low speed, a Stribeck curve: see models/README.md). solimpfriction 0.9999:
           the friction constraint nearly hard, so a stuck wheel does not creep.
           armature = N^2 * rotor inertia = 30^2 * 4e-6 -->
      <joint type="hinge" axis="0 1 0" damping="0.002" frictionloss="0.06" armature="0.0036"
             solimpfriction="0.9999 0.9999 0.001"/>
      <!-- DC motor, control = voltage: torque at the wheel = N Kt/R V - N^2 Kt Ke/R omega
           with N = 30, Kt = Ke = 0.016, R = 4.8: gainprm = Kt/R, biasprm[2] = -Kt Ke/R -->
      <general gear="30" ctrlrange="-12 12" gainprm="0.0033333333333333335" biastype="affine"
               biasprm="0 0 -5.3333333333333333e-05"/>
    </default>
  </default>

  <worldbody>
    <body name="chassis" pos="0 0 0.065" childclass="dwmr">
      <freejoint name="root"/>
      <site name="axle_centre" pos="0 0 0" size="0.005" group="4"/>
      <!-- a camera following the robot (the video of dwmr run): 1.2 m to its right at the start, 0.75 m
           up, aimed 32 deg down at the chassis' middle; trackcom: it moves with the robot's centre of
           mass and keeps its orientation in the world (it never turns with the robot) -->
      <camera name="track" mode="trackcom" pos="0.12 -1.2 0.75" xyaxes="1 0 0 0 0.53 0.848"/>
      <!-- aluminium shell 0.42 x 0.32 x 0.26 m, 4.0 kg, mass on the surface -->
      <geom name="chassis_shell" class="collision" type="box" size="0.21 0.16 0.13"
            pos="0.12 0 0.085" mass="4.0" shellinertia="true" rgba="0.75 0.77 0.8 0.35"/>
      <!-- the same box for renders (visual group 2, massless): the shell above is collision only -->
      <geom name="chassis_visual" class="visual" type="box" size="0.21 0.16 0.13" pos="0.12 0 0.085"
            rgba="0.75 0.77 0.8 0.35"/>
      <!-- 12 V 7 Ah sealed lead-acid battery, 151 x 65 x 94 mm -->
      <geom name="battery" class="visual" type="box" size="0.0755 0.0325 0.047"
            pos="0.10 0 0.005" mass="2.3" rgba="0.15 0.15 0.15 1"/>
      <!-- gearmotors (motor + 30:1 gearbox), 0.35 kg each, axes along y -->
      <geom name="left_motor_body" class="visual" type="cylinder" size="0.0185 0.05"
            pos="0 0.075 0" zaxis="0 1 0" mass="0.35" rgba="0.6 0.6 0.62 1"/>
      <geom name="right_motor_body" class="visual" type="cylinder" size="0.0185 0.05"
            pos="0 -0.075 0" zaxis="0 1 0" mass="0.35" rgba="0.6 0.6 0.62 1"/>
      <!-- power electronics and cabling -->
      <geom name="electronics" class="visual" type="box" size="0.08 0.06 0.02"
            pos="0.15 0 0.10" mass="0.5" rgba="0.1 0.45 0.2 1"/>

      <body name="left_wheel_link" pos="0 0.144 0">
        <joint name="left_wheel"/>
        <geom name="left_wheel_collision" class="wheel_collision" size="0.065 0.0125 0.065"
              mass="0.25" rgba="0.1 0.1 0.1 1"/>
        <geom name="left_wheel_visual" class="visual" type="cylinder" size="0.065 0.0125"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="right_wheel_link" pos="0 -0.144 0">
        <joint name="right_wheel"/>
        <geom name="right_wheel_collision" class="wheel_collision" size="0.065 0.0125 0.065"
              mass="0.25" rgba="0.1 0.1 0.1 1"/>
        <geom name="right_wheel_visual" class="visual" type="cylinder" size="0.065 0.0125"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>

      <!-- passive castors standing in for the front omni wheels: frictionless balls -->
      <body name="left_castor" pos="0.30 0.11 -0.04">
        <geom name="left_castor_ball" class="castor_collision" size="0.025" mass="0.1"
              rgba="0.3 0.3 0.35 1"/>
      </body>
      <body name="right_castor" pos="0.30 -0.11 -0.04">
        <geom name="right_castor_ball" class="castor_collision" size="0.025" mass="0.1"
              rgba="0.3 0.3 0.35 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="left_motor" class="dwmr" joint="left_wheel"/>
    <general name="right_motor" class="dwmr" joint="right_wheel"/>
  </actuator>

  <sensor>
    <!-- motor-shaft angle (before the gear) = gear * wheel angle; the plant quantises it to
         1000 counts per motor revolution -->
    <actuatorpos name="left_encoder" actuator="left_motor"/>
    <actuatorpos name="right_encoder" actuator="right_motor"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.065 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
