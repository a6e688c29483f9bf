"""The real tank: a camera, the calibration and the tracker for the poses, a UDP link to the robot.

    from controller.hardware import real_trial
    run = real_trial(cfg, "competent", seed, "trial.hdf5", camera="0", tank_corners="x,y;...",
                     robot_udp="robot-bridge.local:9000", experimenter=ManualExperimenter())

- robot_udp: :class:`UdpRobotLink` (the wire protocol of docs/hardware.md);
- world: :class:`RealTankWorld` (controller.world.World from a FrameSource, calibration, tracker, link);
- trial: :func:`real_trial` (mirrors controller.loop.simulated_trial), :func:`trial_on_world`;
- robot_emulator: :class:`RobotEmulator`, the robot and camera of a tank emulated on a laptop.
"""

from controller.hardware.robot_udp import AddressError, UdpRobotLink, parse_address
from controller.hardware.settings import HardwareSettings
from controller.hardware.trial import RealTrialRun, open_camera, real_trial, trial_on_world
from controller.hardware.world import HardwareError, RealTankWorld

__all__ = [
    "AddressError", "HardwareError", "HardwareSettings", "RealTankWorld", "RealTrialRun", "UdpRobotLink",
    "open_camera", "parse_address", "real_trial", "trial_on_world",
]
