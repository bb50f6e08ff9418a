"""What a run looks like: the figures, the Rerun recording, the video, and the robot as drawn."""
