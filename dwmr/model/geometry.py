"""The robot's geometry, read from its one source: the MJCF (models/dwmr.xml).

`NOMINAL` is the robot as the MJCF writes it: wheel radius, separation and width, the chassis
shell's size and placement (its centre 0.12 m ahead of the axle), the castors. The simulated
robot's defaults (`ModelParams`) and the controller's nominal r and l (`InnerLoopParams`) are
taken from it, and the figures and the recording draw `of_run(config)`: the nominal robot with the
wheel radii and separation of the run's simulated robot, so a changed radius or axle is drawn as
it was simulated. Read with the standard library's XML parser: nothing here imports MuJoCo
(the bodies as MuJoCo compiles them, for drawing, are dwmr.views.drawing's).

The body frame has its origin at the middle of the driving axle, x forward (towards the
castors), y to the left, z up: the frame of the pose (x1, x2, theta0).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from importlib.resources import files
from pathlib import Path

import numpy as np

ROBOT_XML = Path(str(files("dwmr.models"))) / "dwmr.xml"

@dataclass(frozen=True)
class RobotGeometry:
    """Sizes and placements in the body frame, m (wheel radii per side, as simulated).

    chassis_size: full length, width, height of the shell; chassis_centre: its centre (x, z),
    z above the axle. castors: (x, y) of each castor ball's centre; castor_radius its radius.
    """

    wheel_radius_right: float
    wheel_radius_left: float
    wheel_separation: float
    wheel_width: float
    chassis_size: tuple[float, float, float]
    chassis_centre: tuple[float, float]
    castors: tuple[tuple[float, float], ...]
    castor_radius: float

    @property
    def wheel_radius(self) -> float:
        """The mean radius: the axle centre's height above the floor."""
        return 0.5 * (self.wheel_radius_right + self.wheel_radius_left)

    @property
    def half_axle(self) -> float:
        """l: half the wheel separation."""
        return 0.5 * self.wheel_separation

    def with_robot(self, model: dict) -> RobotGeometry:
        """This geometry with the wheels of a simulated robot (a `ModelParams.as_dict()`)."""
        r = float(model.get("wheel_radius", self.wheel_radius))
        right, left = model.get("wheel_radius_right"), model.get("wheel_radius_left")
        return replace(self, wheel_radius_right=r if right is None else float(right),
                       wheel_radius_left=r if left is None else float(left),
                       wheel_separation=float(model.get("wheel_separation", self.wheel_separation)))

    def outline(self) -> list[np.ndarray]:
        """Polylines of the footprint in the body frame: chassis, right and left wheel, castors,
        heading mark (axle centre to the chassis front)."""
        length, width, _ = self.chassis_size
        cx = self.chassis_centre[0]
        chassis = _rectangle(cx, 0.0, length, width)
        wheels = [_rectangle(0.0, -self.half_axle, 2 * self.wheel_radius_right, self.wheel_width),
                  _rectangle(0.0, self.half_axle, 2 * self.wheel_radius_left, self.wheel_width)]
        a = np.linspace(0.0, 2 * np.pi, 17)
        castors = [np.column_stack([x + self.castor_radius * np.cos(a), y + self.castor_radius * np.sin(a)])
                   for x, y in self.castors]
        heading = np.array([[0.0, 0.0], [cx + length / 2, 0.0]])
        return [chassis, *wheels, *castors, heading]

    def outline_at(self, x1: float, x2: float, theta0: float) -> list[np.ndarray]:
        """The footprint polylines placed at pose (x1, x2, theta0) in the floor frame."""
        c, s = np.cos(theta0), np.sin(theta0)
        rot = np.array([[c, -s], [s, c]])
        return [pts @ rot.T + np.array([x1, x2]) for pts in self.outline()]


def _rectangle(cx: float, cy: float, length: float, width: float) -> np.ndarray:
    """Closed outline (5, 2) of an axis-aligned rectangle in the body frame."""
    hx, hy = length / 2, width / 2
    return np.array(
        [[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy], [cx - hx, cy - hy]]
    )


def _floats(element: ET.Element, attribute: str) -> list[float]:
    return [float(v) for v in element.get(attribute).split()]


def read_mjcf(path: Path = ROBOT_XML) -> RobotGeometry:
    """The geometry written in the robot's MJCF (named elements of models/dwmr.xml)."""
    root = ET.parse(path).getroot()
    named = {e.get("name"): e for e in root.iter() if e.get("name")}
    radius = {side: _floats(named[f"{side}_wheel_collision"], "size")[0] for side in ("right", "left")}
    half_width = _floats(named["right_wheel_collision"], "size")[1]
    y_left = _floats(named["left_wheel_link"], "pos")[1]
    y_right = _floats(named["right_wheel_link"], "pos")[1]
    shell = named["chassis_shell"]
    hx, hy, hz = _floats(shell, "size")
    sx, _, sz = _floats(shell, "pos")
    castors = tuple(tuple(_floats(named[f"{side}_castor"], "pos")[:2]) for side in ("left", "right"))
    return RobotGeometry(
        wheel_radius_right=radius["right"],
        wheel_radius_left=radius["left"],
        wheel_separation=y_left - y_right,
        wheel_width=2 * half_width,
        chassis_size=(2 * hx, 2 * hy, 2 * hz),
        chassis_centre=(sx, sz),
        castors=castors,
        castor_radius=_floats(named["left_castor_ball"], "size")[0],
    )


NOMINAL = read_mjcf()


def of_run(config: dict) -> RobotGeometry:
    """The robot a run simulated: NOMINAL with the wheels of its plant's model parameters (a run
    config's `plant` part, the MuJoCo plant's describe(), holds them as `model`); NOMINAL for a
    plant without a physical robot."""
    model = (config.get("plant") or {}).get("model")
    return NOMINAL.with_robot(model) if isinstance(model, dict) else NOMINAL
