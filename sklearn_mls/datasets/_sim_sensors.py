"""Sensor profiles and beam generation for the simulated scanner.

Two families of sensor are modelled, both by their real beam geometry:

* ``kind="spinning"``: a multi-beam sensor (Velodyne HDL-64E style) whose
  lasers sit at fixed elevations and sweep the full azimuth at
  ``rotation_rate`` Hz with ``azimuth_step_deg`` between firings.
* ``kind="profile"``: a mobile mapper (Optech Lynx style) with one or more 2-D
  profile scanners, each rotating in a vertical plane turned ``yaw`` degrees
  from the driving direction, firing ``angular_step_deg`` apart at
  ``line_rate`` lines per second while the vehicle drives at ``speed`` m/s.

Examples
--------
>>> from sklearn_mls.datasets import get_sensor
>>> s = get_sensor("hdl64e")
>>> s.kind, len(s.elevations_deg)
('spinning', 64)
>>> get_sensor("lynx", speed=5.0).speed
5.0
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SensorProfile", "get_sensor"]


def _hdl64e_elevations():
    upper = np.linspace(2.0, -8.33, 32)
    lower = np.linspace(-8.83, -24.8, 32)
    return tuple(np.round(np.concatenate([upper, lower]), 4).tolist())


@dataclass(frozen=True)
class SensorProfile:
    """Description of a simulated lidar.

    Define a custom sensor by building one of these (or by
    ``get_sensor("hdl64e", azimuth_step_deg=0.35)`` to change a built-in) and
    passing it as ``sensor=`` to :func:`make_street_objects` or
    :func:`make_street_scene`.

    Parameters
    ----------
    name : str
        Free name, reported in metadata.
    kind : {"spinning", "profile"}
        Beam geometry family (see the module docstring).
    height : float
        Height of the optical centre above the ground, metres.
    elevations_deg : tuple of float
        Spinning sensors: elevation of each laser, degrees.
    azimuth_step_deg : float
        Spinning sensors: azimuth between two firings of one laser.
    rotation_rate : float
        Spinning sensors: revolutions per second (used when moving in scenes).
    scanner_yaws_deg : tuple of float
        Profile sensors: yaw of each scanner's plane from the driving
        direction (Lynx: +45 and -45 degrees, an X seen from above).
    scanner_offsets : tuple of (float, float)
        Profile sensors: (forward, left) position of each scanner on the
        vehicle, metres, relative to the trajectory point.
    line_rate : float
        Profile sensors: scan lines per second per scanner.
    angular_step_deg : float
        Profile sensors: angle between two pulses within a line.
    speed : float
        Driving speed, m/s (profile sensors always move; spinning sensors move
        only in scenes).
    min_range, max_range : float
        Returns closer or farther than these are not recorded.
    range_noise : float
        Standard deviation of the range error, metres.
    angle_noise_deg : float
        Standard deviation of the pointing jitter of each pulse, degrees.
    detection_range : float
        Range at which a white (reflectivity 1) surface at normal incidence
        gives a return with probability ``1 - 1/e``; the detection probability
        is ``1 - exp(-refl * cos(incidence) * (detection_range / r) ** 2)``, so
        dark, far and grazing surfaces drop out.
    dropout : float
        Extra fraction of pulses lost at random.
    object_distance : (float, float)
        :func:`make_street_objects`: range of the horizontal distance between
        the sensor (spinning) or the trajectory (profile) and the object's
        centre, metres; sampled by the ``distance_law`` of
        :func:`make_street_objects` (by default as the ground area at each
        distance grows for a spinning sensor, uniformly for a profile one).
    extra : dict
        Free metadata for the user; not used by the simulator.

    Examples
    --------
    A 16-beam spinning sensor (VLP-16-like) on a 1.7 m mast:

    >>> import numpy as np
    >>> from sklearn_mls.datasets import SensorProfile, make_street_objects
    >>> vlp16 = SensorProfile(name="vlp16", kind="spinning", height=1.7,
    ...     elevations_deg=tuple(np.linspace(15, -15, 16)),
    ...     azimuth_step_deg=0.2, range_noise=0.03, object_distance=(3, 20))
    >>> X, y = make_street_objects(1, classes=["car"], sensor=vlp16,
    ...     random_state=0, min_points=5)
    >>> len(X)
    1
    """

    name: str
    kind: str
    height: float
    elevations_deg: tuple = ()
    azimuth_step_deg: float = 0.17
    rotation_rate: float = 10.0
    scanner_yaws_deg: tuple = (45.0, -45.0)
    scanner_offsets: tuple = ((-0.6, 0.35), (-0.6, -0.35))
    line_rate: float = 100.0
    angular_step_deg: float = 0.2
    speed: float = 10.0
    min_range: float = 0.9
    max_range: float = 120.0
    range_noise: float = 0.02
    angle_noise_deg: float = 0.01
    detection_range: float = 50.0
    dropout: float = 0.02
    object_distance: tuple = (3.0, 40.0)
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if self.kind not in ("spinning", "profile"):
            raise ValueError(
                "SensorProfile.kind must be 'spinning' or 'profile', "
                f"got {self.kind!r}."
            )
        if self.kind == "spinning" and len(self.elevations_deg) == 0:
            raise ValueError("a spinning SensorProfile needs elevations_deg.")
        if self.kind == "profile" and len(self.scanner_yaws_deg) != len(
            self.scanner_offsets
        ):
            raise ValueError(
                "scanner_yaws_deg and scanner_offsets must have the same length."
            )
        for name in (
            "height",
            "azimuth_step_deg",
            "line_rate",
            "angular_step_deg",
            "speed",
            "max_range",
            "detection_range",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(
                    f"SensorProfile.{name} must be > 0, got {getattr(self, name)!r}."
                )
        if not 0 <= self.dropout < 1:
            raise ValueError(
                f"SensorProfile.dropout must be in [0, 1), got {self.dropout!r}."
            )
        lo, hi = self.object_distance
        if not 0 < lo <= hi:
            raise ValueError(
                "SensorProfile.object_distance must satisfy 0 < lo <= hi, "
                f"got {self.object_distance!r}."
            )


_BUILTIN = {
    "hdl64e": SensorProfile(
        name="hdl64e",
        kind="spinning",
        height=1.9,
        elevations_deg=_hdl64e_elevations(),
        azimuth_step_deg=0.17,
        rotation_rate=10.0,
        min_range=0.9,
        max_range=120.0,
        range_noise=0.02,
        angle_noise_deg=0.02,
        detection_range=45.0,
        dropout=0.03,
        object_distance=(3.0, 40.0),
    ),
    "lynx": SensorProfile(
        name="lynx",
        kind="profile",
        height=2.6,
        scanner_yaws_deg=(45.0, -45.0),
        scanner_offsets=((-0.6, 0.35), (-0.6, -0.35)),
        line_rate=100.0,
        angular_step_deg=0.2,
        speed=8.0,
        min_range=1.0,
        max_range=200.0,
        range_noise=0.008,
        angle_noise_deg=0.005,
        detection_range=90.0,
        dropout=0.01,
        object_distance=(3.0, 15.0),
    ),
}


def get_sensor(sensor="hdl64e", **overrides):
    """Return a :class:`SensorProfile` by name, or validate one given.

    Parameters
    ----------
    sensor : {"hdl64e", "lynx"} or SensorProfile, default="hdl64e"
        A built-in name or a profile.
    **overrides
        Fields to replace (``dataclasses.replace``).

    Returns
    -------
    SensorProfile
    """
    if isinstance(sensor, SensorProfile):
        prof = sensor
    elif isinstance(sensor, str) and sensor.lower() in _BUILTIN:
        prof = _BUILTIN[sensor.lower()]
    else:
        raise ValueError(
            f"unknown sensor {sensor!r}: use one of {sorted(_BUILTIN)} "
            "or a SensorProfile."
        )
    if overrides:
        bad = set(overrides) - {f.name for f in dataclasses.fields(SensorProfile)}
        if bad:
            raise ValueError(f"unknown SensorProfile field(s) {sorted(bad)}.")
        prof = dataclasses.replace(prof, **overrides)
    return prof


# ------------------------------------------------------------ beam generation
def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def spinning_rays_for_box(sensor, origin, lo, hi, rng, elev=None, pad=0.05):
    """Beams of one static revolution of a spinning sensor that can hit a box.

    Returns unit directions (n, 3) and the laser index (n,); every beam
    starts at ``origin``.
    """
    elev = np.deg2rad(np.asarray(sensor.elevations_deg)) if elev is None else elev
    lo = np.asarray(lo) - pad
    hi = np.asarray(hi) + pad
    ox, oy, oz = origin
    cx, cy = (
        np.array([lo[0], hi[0], hi[0], lo[0]]) - ox,
        np.array([lo[1], lo[1], hi[1], hi[1]]) - oy,
    )
    a_c = np.arctan2(0.5 * (lo[1] + hi[1]) - oy, 0.5 * (lo[0] + hi[0]) - ox)
    rel = _wrap(np.arctan2(cy, cx) - a_c)
    inside = lo[0] <= ox <= hi[0] and lo[1] <= oy <= hi[1]
    step = np.deg2rad(sensor.azimuth_step_deg)
    phase = rng.uniform(0, step)
    if inside:
        a0, a1 = -np.pi, np.pi
        a_c = 0.0
    else:
        a0, a1 = rel.min(), rel.max()
    k0 = int(np.ceil((a_c + a0 - phase) / step))
    k1 = int(np.floor((a_c + a1 - phase) / step))
    az = phase + step * np.arange(k0, k1 + 1)
    # elevation window of the box
    dxm = max(lo[0] - ox, 0.0, ox - hi[0])
    dym = max(lo[1] - oy, 0.0, oy - hi[1])
    dmin = max(np.hypot(dxm, dym), 1e-3)
    dmax = np.hypot(np.abs(cx).max(), np.abs(cy).max())
    zt, zb = hi[2] - oz, lo[2] - oz
    emax = np.arctan2(zt, dmin if zt > 0 else dmax)
    emin = np.arctan2(zb, dmin if zb < 0 else dmax)
    lasers = np.nonzero((elev >= emin - 0.002) & (elev <= emax + 0.002))[0]
    if az.size == 0 or lasers.size == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    # pointing jitter per firing (encoder) and per laser (calibration)
    s = np.deg2rad(sensor.angle_noise_deg)
    if s > 0:
        az = az + rng.normal(0, s, az.shape)
    el = elev[lasers] + (rng.normal(0, s, lasers.shape) if s > 0 else 0.0)
    ca, sa = np.cos(az), np.sin(az)
    ce, se = np.cos(el), np.sin(el)
    dirs = np.empty((az.size, lasers.size, 3))
    dirs[..., 0] = ca[:, None] * ce[None, :]
    dirs[..., 1] = sa[:, None] * ce[None, :]
    dirs[..., 2] = se[None, :]
    return dirs.reshape(-1, 3), np.tile(lasers, az.size)


_BOX_EDGES = np.array(
    [
        (0, 1),
        (1, 3),
        (3, 2),
        (2, 0),
        (4, 5),
        (5, 7),
        (7, 6),
        (6, 4),
        (0, 4),
        (1, 5),
        (2, 6),
        (3, 7),
    ]
)


def profile_rays_for_box(sensor, p0, heading, lo, hi, rng, pad=0.05):
    """Beams of a driving profile-scanner system that can hit a box.

    The vehicle passes ``p0`` (x, y; the trajectory point at t = 0) driving
    along ``heading`` (radians). For every scan line whose plane cuts the
    box, only the pulses inside the angular window of the cut are generated.
    Returns origins, directions, the scanner index and the time of each pulse.
    """
    lo = np.asarray(lo, dtype=np.float64) - pad
    hi = np.asarray(hi, dtype=np.float64) + pad
    corners = np.array(
        [[(hi if (k >> a) & 1 else lo)[a] for a in range(3)] for k in range(8)]
    )
    u = np.array([np.cos(heading), np.sin(heading), 0.0])
    left = np.array([-u[1], u[0], 0.0])
    zaxis = np.array([0.0, 0.0, 1.0])
    base = np.array([p0[0], p0[1], sensor.height])
    dth = np.deg2rad(sensor.angular_step_deg)
    ea = corners[_BOX_EDGES[:, 0]]
    eb = corners[_BOX_EDGES[:, 1]]
    out_o, out_d, out_s, out_t = [], [], [], []
    for k, (yaw_deg, (fo, lo_)) in enumerate(
        zip(sensor.scanner_yaws_deg, sensor.scanner_offsets)
    ):
        yaw = np.deg2rad(yaw_deg)
        h = np.cos(yaw) * u + np.sin(yaw) * left
        n = np.cross(h, zaxis)
        o0 = base + fo * u + lo_ * left
        nu = float(n @ u) * sensor.speed
        if abs(nu) < 1e-9:
            continue
        dc = (corners - o0) @ n
        # margin: the vehicle moves during one mirror turn
        slack = abs(nu) / sensor.line_rate
        t_a, t_b = sorted(((dc.min() - slack) / nu, (dc.max() + slack) / nu))
        phase = rng.uniform(0, 1.0)
        i0 = int(np.ceil(t_a * sensor.line_rate - phase))
        i1 = int(np.floor(t_b * sensor.line_rate - phase))
        if i1 < i0:
            continue
        t_line = (np.arange(i0, i1 + 1) + phase) / sensor.line_rate
        o_line = o0 + t_line[:, None] * sensor.speed * u
        # where each line's plane cuts the box edges (lines x 12)
        da = (ea - o0) @ n - (t_line * nu)[:, None]
        db = (eb - o0) @ n - (t_line * nu)[:, None]
        denom = np.where(np.abs(db - da) < 1e-12, 1e-12, db - da)
        s = -da / denom
        valid = (s >= 0) & (s <= 1)
        pts = ea[None] + s[..., None] * (eb - ea)[None]
        rel = pts - o_line[:, None, :]
        a = rel @ h
        bz = rel @ zaxis
        ang = np.arctan2(bz, a)
        cnt_valid = valid.sum(1)
        mean_a = np.where(valid, a, 0).sum(1) / np.maximum(cnt_valid, 1)
        mean_b = np.where(valid, bz, 0).sum(1) / np.maximum(cnt_valid, 1)
        th_c = np.arctan2(mean_b, mean_a)
        relang = _wrap(ang - th_c[:, None])
        rmin = np.where(valid, relang, np.inf).min(1) - 2 * dth
        rmax = np.where(valid, relang, -np.inf).max(1) + 2 * dth
        # a line plane may also just touch: use the corner slack lines too
        inside = np.all((o_line >= lo - 0.01) & (o_line <= hi + 0.01), axis=1)
        rmin = np.where(inside, -np.pi, rmin)
        rmax = np.where(inside, np.pi, rmax)
        ang_phase = rng.uniform(0, dth)
        m0 = np.where(
            cnt_valid > 0, np.ceil((th_c + rmin - ang_phase) / dth), 0
        ).astype(np.int64)
        m1 = np.where(
            cnt_valid > 0, np.floor((th_c + rmax - ang_phase) / dth), -1
        ).astype(np.int64)
        cnt = np.maximum(m1 - m0 + 1, 0)
        if cnt.sum() == 0:
            continue
        line_idx = np.repeat(np.arange(t_line.size), cnt)
        first = np.repeat(np.cumsum(cnt) - cnt, cnt)
        m = m0[line_idx] + (np.arange(cnt.sum()) - first)
        th = ang_phase + m * dth
        if sensor.angle_noise_deg > 0:  # mirror jitter, per line
            th = (
                th
                + rng.normal(0, np.deg2rad(sensor.angle_noise_deg), t_line.size)[
                    line_idx
                ]
            )
        # the vehicle moves while the mirror turns
        frac = np.mod(th, 2 * np.pi) / (2 * np.pi)
        t = t_line[line_idx] + frac / sensor.line_rate
        o = o0 + t[:, None] * sensor.speed * u
        d = np.cos(th)[:, None] * h + np.sin(th)[:, None] * zaxis
        out_o.append(o)
        out_d.append(d)
        out_s.append(np.full(t.size, k, dtype=np.int64))
        out_t.append(t)
    if not out_o:
        return (
            np.zeros((0, 3)),
            np.zeros((0, 3)),
            np.zeros(0, dtype=np.int64),
            np.zeros(0),
        )
    return (
        np.concatenate(out_o),
        np.concatenate(out_d),
        np.concatenate(out_s),
        np.concatenate(out_t),
    )


def intensity(refl, cos, t, sensor, rng):
    """A calibrated-looking intensity in [0, 255]."""
    val = (
        refl
        * (0.3 + 0.7 * np.maximum(cos, 0.0))
        * np.clip(20.0 / np.maximum(t, 1.0), 0.2, 1.0) ** 0.5
    )
    val = val * rng.lognormal(0.0, 0.1, size=t.shape)
    return np.clip(np.round(val * 255.0), 0, 255)
