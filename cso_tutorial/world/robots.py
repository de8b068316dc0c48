"""Robot and range-sensor specifications, with the manufacturers' datasheet numbers.

Both robots are driven as differential-drive bodies with commands ``(v, w)``: the Pioneer 3-AT is
skid-steer and turns in place; the LIMO has a four-wheel differential mode besides Ackermann, and
that mode is what the exploration course uses.

Two kinds of range sensor share :class:`LidarSpec` (both are cast as a planar fan of beams by
:class:`~cso_tutorial.world.lidar.Lidar`): the scanning lidars (the LIMO's YDLIDAR X2L, the CSO
paper's real robot) and the LIMO's ORBBEC Dabai depth camera seen as a 2D range fan
(:data:`ORBBEC_DABAI`, :func:`depth_camera`; our stand-in for the sensor of the paper's
simulated experiments, which its supplement does not name: Active Neural SLAM and
NeuralCoMapping map from egocentric depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RobotSpec:
    """A rectangular diff-drive robot.

    Attributes:
        name: Label.
        length: Body length along the heading, metres.
        width: Body width, metres.
        mass: Kilograms.
        v_min: Lowest linear speed command, m/s (0 means no reversing).
        v_max: Highest linear speed command, m/s.
        w_max: Highest angular speed magnitude, rad/s.
        lidar_offset: Lidar position ahead of the centre of rotation, metres.
        camera_offset: Depth camera position ahead of the centre of rotation, metres (the
            camera looks along the heading).
    """

    name: str
    length: float
    width: float
    mass: float
    v_min: float
    v_max: float
    w_max: float
    lidar_offset: float
    camera_offset: float = 0.0

    @property
    def radius(self) -> float:
        """Circumscribed radius of the footprint, metres."""
        return 0.5 * float(np.hypot(self.length, self.width))

    @property
    def inscribed_radius(self) -> float:
        return 0.5 * min(self.length, self.width)

    def footprint(self) -> np.ndarray:
        """Footprint corners ``(4, 2)`` in the robot frame (x forward, y left), metres."""
        hl, hw = 0.5 * self.length, 0.5 * self.width
        return np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])


#: Pioneer 3-AT: 508 x 497 mm body, 12 kg; the short-range paper commands v in [0, 1] m/s,
#: w in [-1, 1] rad/s (firmware limit 1.2 m/s); laser 160 mm ahead of the centre of rotation.
PIONEER_3AT = RobotSpec(
    name="Pioneer 3-AT",
    length=0.508,
    width=0.497,
    mass=12.0,
    v_min=0.0,
    v_max=1.0,
    w_max=1.0,
    lidar_offset=0.16,
)

#: AgileX LIMO: 322 x 220 mm body, 4.8 kg, top speed 1 m/s; lidar on top near the centre; the
#: ORBBEC Dabai depth camera in the front of the upper deck, taken as 0.1 m ahead of the centre
#: (behind the 0.161 m front bumper, so the body never occludes it).
LIMO = RobotSpec(
    name="AgileX LIMO",
    length=0.322,
    width=0.220,
    mass=4.8,
    v_min=0.0,
    v_max=1.0,
    w_max=1.0,
    lidar_offset=0.0,
    camera_offset=0.1,
)

ROBOTS = {"pioneer": PIONEER_3AT, "limo": LIMO}


@dataclass(frozen=True)
class LidarSpec:
    """A planar range sensor: a scanning lidar, or a depth camera seen as a fan of beams.

    Attributes:
        name: Label.
        fov: Field of view in radians, centred on the robot heading, in ``(0, 2 pi]``.
        n_beams: Number of beams (>= 1); for a 360-degree scanner the last beam does not repeat
            the first.
        range_min: Readings closer than this are reported as ``range_min``, metres.
        range_max: Beams that hit nothing within this are reported as ``range_max`` and flagged
            ``hit=False``, metres.
        noise_sigma_near: Range noise standard deviation within ``noise_near_range``, metres.
        noise_near_range: Distance up to which the noise is absolute, metres.
        noise_fraction_far: Beyond it the noise is this fraction of the range.
        invalid_below_min: A return closer than ``range_min`` is invalid (flagged
            ``valid=False`` in the scan, and the map ignores that beam) instead of being reported
            as ``range_min``: a depth camera returns no depth inside its minimum range, while a
            lidar's near return still tells that something is there. False keeps the lidars'
            behaviour.
    """

    name: str
    fov: float
    n_beams: int
    range_min: float
    range_max: float
    noise_sigma_near: float = 0.0
    noise_near_range: float = 1.0
    noise_fraction_far: float = 0.0
    invalid_below_min: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.n_beams, bool) or int(self.n_beams) != self.n_beams or self.n_beams < 1:
            raise ValueError(f"LidarSpec.n_beams must be an integer >= 1, got {self.n_beams!r}")
        if not 0.0 < self.fov <= 2 * np.pi + 1e-9:
            raise ValueError(f"LidarSpec.fov must be in (0, 2 pi] radians, got {self.fov}")
        if not 0.0 <= self.range_min < self.range_max:
            raise ValueError(
                f"LidarSpec needs 0 <= range_min < range_max metres, got range_min="
                f"{self.range_min}, range_max={self.range_max}"
            )

    def angles(self) -> np.ndarray:
        """Beam angles in the lidar frame, radians, from right (negative) to left."""
        if np.isclose(self.fov, 2 * np.pi):
            return -np.pi + np.arange(self.n_beams) * (2 * np.pi / self.n_beams)
        return np.linspace(-self.fov / 2, self.fov / 2, self.n_beams)

    def noise_sigma(self, ranges: np.ndarray) -> np.ndarray:
        """Datasheet noise model: absolute near, proportional far (metres)."""
        return np.where(
            ranges <= self.noise_near_range,
            self.noise_sigma_near,
            self.noise_fraction_far * ranges,
        )


#: The short-range paper's scanner: 180 degrees, 61 beams (3 degree spacing), 0.08 to 10 m,
#: noiseless.
PIONEER_LIDAR = LidarSpec(
    name="180deg 61-beam (short-range paper)",
    fov=np.pi,
    n_beams=61,
    range_min=0.08,
    range_max=10.0,
)

#: EAI YDLIDAR X2L at 6 Hz: 360 degrees at 0.72 degree steps (500 beams), 0.12 to 8 m; noise is
#: off by default, :func:`with_noise` turns on the datasheet's 2 cm within 1 m, then 3.5 %.
YDLIDAR_X2L = LidarSpec(
    name="YDLIDAR X2L",
    fov=2 * np.pi,
    n_beams=500,
    range_min=0.12,
    range_max=8.0,
)


#: ORBBEC Dabai (the LIMO's depth camera): depth field of view 67.9 degrees horizontal, 0.3 to
#: 3.0 m, 640 depth columns. Sensed as a 2D fan of :data:`DEPTH_BEAMS` beams (one per 5.3
#: columns; :func:`depth_camera` picks another count), the range image's row at the camera's
#: height. Returns below 0.3 m are invalid (no depth), beams with no return within 3.0 m see
#: floor up to 3.0 m (free space, nothing occupied): see :class:`LidarSpec` and
#: :meth:`~cso_tutorial.mapping.occupancy.OccupancyGrid.integrate`.
DEPTH_BEAMS = 120
DABAI_FOV_DEG = 67.9
DABAI_COLUMNS = 640
ORBBEC_DABAI = LidarSpec(
    name="ORBBEC Dabai depth (2D fan)",
    fov=float(np.deg2rad(DABAI_FOV_DEG)),
    n_beams=DEPTH_BEAMS,
    range_min=0.3,
    range_max=3.0,
    invalid_below_min=True,
)


def depth_camera(n_beams: int = DEPTH_BEAMS) -> LidarSpec:
    """The :data:`ORBBEC_DABAI` fan with ``n_beams`` beams (an integer in 1 .. 640, the
    camera's depth columns).

    Raises:
        ValueError: ``n_beams`` is not an integer in 1 .. 640.
    """
    if isinstance(n_beams, bool) or not isinstance(n_beams, int | np.integer):
        raise ValueError(f"depth_camera: n_beams must be an integer, got {n_beams!r}")
    if not 1 <= n_beams <= DABAI_COLUMNS:
        raise ValueError(
            f"depth_camera: n_beams must be in 1 .. {DABAI_COLUMNS} (the depth columns), "
            f"got {n_beams}"
        )
    from dataclasses import replace

    return replace(ORBBEC_DABAI, n_beams=int(n_beams))


def with_noise(spec: LidarSpec) -> LidarSpec:
    """The same lidar with the X2L datasheet error model (2 cm within 1 m, then 3.5 %)."""
    from dataclasses import replace

    return replace(spec, noise_sigma_near=0.02, noise_near_range=1.0, noise_fraction_far=0.035)
