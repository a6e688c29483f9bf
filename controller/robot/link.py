"""The link to the real robot (docs/method.md §7): what the controller sends it, independent of the transport.

The real RoboFish robot runs its own low-level control (rotate towards the target, then drive, with PID
controllers of heading and speed and linear ramps); the controller only tells it, once per control step,
where to go next and how fast it may go. A UDP, serial or ROS implementation satisfies this protocol; the
simulated robot (:class:`controller.robot.simulated.SimulatedRobot`) offers the same ``send``.

Units: the target in world centimetres (origin at the tank centre, y up, docs/method.md §1); the speed cap in cm/s.
A target of ``None`` means "hold still" (tracking lost, phase stopped).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

if TYPE_CHECKING:
    from controller.world import Pose


@runtime_checkable
class RobotLink(Protocol):
    """Send the robot its next target and speed cap; one call per control step."""

    def send(self, target_cm: tuple[float, float] | None, speed_cap_cm_s: float) -> None:
        """Set the next target (None: stop and hold still) and the speed cap for this step.

        Implementations clamp the target cfg.robot.target_margin_cm inside the walls and the cap to
        cfg.robot.speed_cap_cm_s before it reaches the motors; they must not block the control loop.
        """
        ...

    def close(self) -> None:
        """Stop the robot and release the transport."""
        ...


class LinkCapabilities:
    """What a link may do besides ``send``, declared with what a link that cannot answers; a link that
    can (controller.hardware.robot_udp.UdpRobotLink) overrides them. The real tank's world
    (controller.hardware.world.RealTankWorld) calls them on every link, probing for none:

    - ``tells_camera_pose``: the link passes the camera's robot pose on (``camera_pose``, set each step);
    - ``poll()``: read the robot's reports (None: none new, or the link reads none);
    - ``fresh_odometry(max_age_s)``: the robot's own pose if reported within ``max_age_s`` (else None);
    - ``stats()``: the link's counters for the trial's summary ({} when it keeps none);
    - ``report_age_s()``: how long ago the robot last reported (s; None: never, or the link reads none);
    - ``address_text``, ``last_rtt_s``, ``sent``: where it sends, the last round trip (s), datagrams sent
      (None where the link does not say).
    """

    tells_camera_pose: bool = False
    camera_pose: Pose | None = None
    address_text: str | None = None
    last_rtt_s: float | None = None
    sent: int | None = None

    def report_age_s(self) -> float | None:
        return None

    def poll(self) -> object | None:
        return None

    def fresh_odometry(self, max_age_s: float) -> Pose | None:
        return None

    def stats(self) -> dict:
        return {}
