"""Paper A's ten target classes as compounds of MuJoCo primitives, for the cluttered tray of
``jaxgrasp.sim.clutter``.

What each is in simulation:

======================  =====================================================================
attractor               upright cylinder, r 18 mm, 60 mm tall (paper A: "cylindrical shape")
beam                    box 120 x 24 x 24 mm
bottle                  lying cylinder r 22 mm, 120 mm long, with a neck r 10 mm, 30 mm long
correction_pen          square-section box 100 x 18 x 18 mm
pliers                  two 100 x 12 x 10 mm handles in a narrow V
ring                    twelve capsules (tube r 6 mm) on a 28 mm circle, lying flat
scissors                two 110 x 10 x 8 mm blades crossed at 30 deg
sponge                  box 90 x 60 x 36 mm, 20 g
screwdriver             capsule handle r 13 mm + capsule shaft r 4 mm, 182 mm in all
wrench                  flat bar 140 x 18 x 8 mm with a 30 x 32 mm head
======================  =====================================================================

Each class has its own saturated colour (hues 36 deg apart) over a random-dot texture, so that
a classical colour detector can identify it and stereo block matching has texture to match.

Units: metres, radians, kilograms.
"""

from __future__ import annotations

import colorsys
import dataclasses
import functools

import numpy as np


@dataclasses.dataclass(frozen=True)
class Part:
    """One primitive of an object: shape "box" (half extents), "cylinder" (radius, half
    length) or "capsule" (radius, half length), its centre [m] and orientation (yaw about z,
    then pitch about y) [rad] in the object frame. Cylinders and capsules run along their own z
    axis; pitch = pi/2 lays them along x."""

    shape: str
    size: tuple
    pos: tuple = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    pitch: float = 0.0

    @property
    def quat(self) -> np.ndarray:
        """Orientation in the object frame as a wxyz quaternion: yaw about z, then pitch about
        the turned y (q_z(yaw) * q_y(pitch))."""
        cy, sy = np.cos(self.yaw / 2), np.sin(self.yaw / 2)
        cp, sp = np.cos(self.pitch / 2), np.sin(self.pitch / 2)
        return np.array([cy * cp, -sy * sp, cy * sp, sy * cp])


@dataclasses.dataclass(frozen=True)
class ObjectClass:
    """An object class: its parts (object frame: origin at the centre of the footprint, z up,
    resting on the plane z = -half_height), colour hue [deg], mass [kg]."""

    name: str
    parts: tuple
    half_height: float
    hue_deg: float
    mass: float = 0.08

    @property
    def rgba(self) -> tuple:
        r, g, b = colorsys.hsv_to_rgb(self.hue_deg / 360.0, 0.9, 0.85)
        return (r, g, b, 1.0)

    def footprint_mask(self, res_m: float = 0.0005, size: int = 512) -> np.ndarray:
        """(size, size) bool: the class seen from straight above at yaw 0, resting as it does
        (the object frame's x to image +u, y to +v, its origin at the image centre), res_m
        [m/px]. Boxes as turned rectangles, capsules and cylinders laid along x (pitch pi/2)
        as rectangles (capsules with round ends), upright ones as discs."""
        import cv2

        if not (res_m > 0 and size > 0):
            raise ValueError(f"res_m and size must be > 0, got {res_m}, {size}")
        mask = np.zeros((size, size), np.uint8)
        for p in self.parts:
            c = np.array([size / 2 + p.pos[0] / res_m, size / 2 + p.pos[1] / res_m])
            if p.shape != "box" and abs(p.pitch) < 1e-6:  # upright: its disc
                cv2.circle(
                    mask, tuple(np.round(c).astype(int)), int(round(p.size[0] / res_m)), 1, -1
                )
                continue
            hx, hy = (p.size[0], p.size[1]) if p.shape == "box" else (p.size[1], p.size[0])
            box = cv2.boxPoints((tuple(c), (2 * hx / res_m, 2 * hy / res_m), np.rad2deg(p.yaw)))
            cv2.fillConvexPoly(mask, np.round(box).astype(np.int32), 1)
            if p.shape == "capsule":  # the round ends
                u = np.array([np.cos(p.yaw), np.sin(p.yaw)]) * hx / res_m
                for end in (c + u, c - u):
                    cv2.circle(
                        mask, tuple(np.round(end).astype(int)), int(round(hy / res_m)), 1, -1
                    )
        return mask.astype(bool)

    @functools.cached_property
    def footprint_area_m2(self) -> float:
        """The area [m^2] the class covers seen from straight above (``footprint_mask``)."""
        return float(self.footprint_mask().sum()) * 0.0005**2


def _ring_parts(radius: float, tube: float, n: int = 12) -> tuple:
    """A torus of n capsules, each along the tangent of its place on the circle."""
    half = radius * np.sin(np.pi / n)
    return tuple(
        Part(
            "capsule",
            (tube, half),
            (radius * np.cos(a), radius * np.sin(a), 0.0),
            yaw=float(a + np.pi / 2),
            pitch=np.pi / 2,
        )
        for a in (2 * np.pi * k / n for k in range(n))
    )


_H = np.pi / 2
CLASSES: dict[str, ObjectClass] = {
    c.name: c
    for c in (
        ObjectClass("attractor", (Part("cylinder", (0.018, 0.03)),), 0.03, 0.0),
        ObjectClass("beam", (Part("box", (0.06, 0.012, 0.012)),), 0.012, 36.0),
        ObjectClass(
            "bottle",
            (
                Part("cylinder", (0.022, 0.06), (-0.015, 0, 0), pitch=_H),
                Part("cylinder", (0.010, 0.015), (0.06, 0, -0.012), pitch=_H),
            ),
            0.022,
            72.0,
            mass=0.06,
        ),
        ObjectClass("correction_pen", (Part("box", (0.05, 0.009, 0.009)),), 0.009, 108.0, 0.03),
        ObjectClass(
            "pliers",
            (
                Part("box", (0.05, 0.006, 0.005), (0, 0.009, 0), yaw=-0.12),
                Part("box", (0.05, 0.006, 0.005), (0, -0.009, 0), yaw=0.12),
            ),
            0.005,
            144.0,
        ),
        ObjectClass("ring", _ring_parts(0.028, 0.006), 0.006, 180.0, mass=0.03),
        ObjectClass(
            "scissors",
            (
                Part("box", (0.055, 0.005, 0.004), yaw=0.26),
                Part("box", (0.055, 0.005, 0.004), yaw=-0.26),
            ),
            0.004,
            216.0,
            mass=0.04,
        ),
        ObjectClass("sponge", (Part("box", (0.045, 0.03, 0.018)),), 0.018, 252.0, mass=0.02),
        ObjectClass(
            "screwdriver",
            (
                Part("capsule", (0.013, 0.035), (-0.035, 0, 0), pitch=_H),
                Part("capsule", (0.004, 0.045), (0.05, 0, -0.009), pitch=_H),
            ),
            0.013,
            288.0,
            mass=0.05,
        ),
        ObjectClass(
            "wrench",
            (
                Part("box", (0.07, 0.009, 0.004), (-0.01, 0, 0)),
                Part("box", (0.015, 0.016, 0.004), (0.07, 0, 0)),
            ),
            0.004,
            324.0,
            mass=0.06,
        ),
    )
}
CLASS_NAMES = tuple(CLASSES)
