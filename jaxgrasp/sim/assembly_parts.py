"""Paper D's parts and tools as the assembly cell holds them, the distractors beside them, and
where each part is grasped: the catalogue of ``jaxgrasp.sim.assembly_cell``.

``PARTS`` are ``table_scenes.PAPER_D``'s primitives (the detection renders' parts: paper D gives
no dimensions), the sheave's hub taller; ``DISTRACTORS`` (an Allen key, a wrench, pliers) are
never in a detector's training labels. ``grasp_of`` gives ``grasp.assembly``'s grasp of a part
from its labels' centres on the table. Units: metres, radians, kilograms.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxgrasp.sim.clutter_objects import Part
from jaxgrasp.sim.table_scenes import PAPER_D, LabelledObject

_H = np.pi / 2

# Paper D's evaluation adds tools the detector was never trained on; labelled "distractor" so a
# dataset can leave them out of its annotations.
DISTRACTORS = (
    LabelledObject(
        "allen_key",
        (
            Part("box", (0.045, 0.0035, 0.0035), (-0.01, 0, 0)),
            Part("box", (0.0035, 0.014, 0.0035), (0.0315, 0.0105, 0)),
        ),  # fmt: skip
        ("distractor",) * 2,
        0.0035,
        0.058,
    ),
    LabelledObject(
        "wrench",
        (
            Part("box", (0.065, 0.009, 0.004), (-0.015, 0, 0)),
            Part("cylinder", (0.017, 0.004), (0.065, 0, 0)),
            Part("cylinder", (0.012, 0.004), (-0.085, 0, 0)),
        ),  # fmt: skip
        ("distractor",) * 3,
        0.004,
        0.1,
    ),
    LabelledObject(
        "pliers",
        (
            Part("box", (0.05, 0.006, 0.005), (-0.035, 0.012, 0), yaw=-0.12),
            Part("box", (0.05, 0.006, 0.005), (-0.035, -0.012, 0), yaw=0.12),
            Part("box", (0.03, 0.01, 0.006), (0.045, 0, 0)),
        ),  # fmt: skip
        ("distractor",) * 3,
        0.006,
        0.09,
    ),
)


def _cell_part(obj: LabelledObject) -> LabelledObject:
    """PAPER_D's object as the cell holds it: the sheave's hub stands 25 mm above its web (a
    real sheave's hub; the detection renders' hub stands 5 mm above it, too little for the
    pads to hold); the others as they are."""
    if obj.name != "sheave":
        return obj
    hub = Part("cylinder", (0.012, 0.02), (0.0, 0.0, 0.01))  # from the table to 40 mm
    return dataclasses.replace(obj, parts=(*obj.parts[:-1], hub))


PARTS = tuple(_cell_part(o) for o in PAPER_D)
OBJECTS = PARTS + DISTRACTORS
PART_NAMES = tuple(o.name for o in PARTS)
# height of the TCP (the pads' centre) at the grasp [m]: the pads (40 mm tall) clear the table
# and close on the handle, the cap's upper step, the sheave's hub, the belt's rim
GRASP_Z_M = {"bearing_cap": 0.037, "sheave": 0.037, "belt": 0.021, "screwdriver": 0.022,
             "ratchet": 0.022}  # fmt: skip
BELT_RADIUS_M = 0.055  # the belt's ring (table_scenes.PAPER_D), taken by its rim
PART_MASS_KG = {"bearing_cap": 0.12, "sheave": 0.1, "belt": 0.02, "screwdriver": 0.06,
                "ratchet": 0.12, "allen_key": 0.02, "wrench": 0.1, "pliers": 0.15}  # fmt: skip


def label_centres(obj: LabelledObject, pos, R) -> dict[str, np.ndarray]:
    """(x, y) [m] of each label's parts (the mean of their centres) of ``obj`` at position
    ``pos`` (3,) and rotation ``R`` (3, 3)."""
    out: dict[str, list] = {}
    for part, label in zip(obj.parts, obj.labels, strict=True):
        out.setdefault(label, []).append(np.asarray(pos) + R @ np.asarray(part.pos))
    return {k: np.mean(v, axis=0)[:2] for k, v in out.items()}


def grasp_of(name: str, centres: dict):
    """``grasp.assembly``'s grasp of part ``name`` from its labels' centres (table, [m]): a
    tool's handle and shank, a round part's centre, the belt's rim (``BELT_RADIUS_M``)."""
    from jaxgrasp.grasp import assembly as A

    if name not in PART_NAMES:
        raise ValueError(f"name must be one of paper D's parts {list(PART_NAMES)}, got {name!r}")
    z = GRASP_Z_M[name]
    if f"{name}_handle" in centres:
        return A.tool_grasp(centres[f"{name}_handle"], centres[f"{name}_shank"], z)
    if name == "belt":
        return A.rim_grasp(centres[name], BELT_RADIUS_M, z)
    return A.centre_grasp(centres[name], z)
