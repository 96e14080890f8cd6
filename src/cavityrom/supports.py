"""The supports of docs/design.md, by name: what each clamps and how the tuner acts on it.

A leaf module (it imports nothing of cavityrom), so every stage can speak of supports without
importing another stage.

- ``free-free``: no support; the tuner squeezes the two end faces (equal and opposite forces).
- ``fixed-free``: the right end face (``end_right``, largest z) clamped, left end free (the
  paper's eq. 15); the tuner pushes the free left end.
- ``mid-fixed``: the wall cross-section in the mid-plane (``mid``) clamped, both ends free;
  the tuner squeezes the end faces.
- ``fixed-fixed``: both end faces clamped; a clamped end cannot be actuated, so it has modes but
  no ROM for control.

Examples
--------
>>> CLAMPED_BOUNDARIES["fixed-free"]
('end_right',)
>>> "fixed-fixed" in ACTUATED_SUPPORTS
False
"""

from __future__ import annotations

__all__ = ["SUPPORTS", "ACTUATED_SUPPORTS", "CLAMPED_BOUNDARIES", "ACTUATION"]

#: The four supports, by name.
SUPPORTS: tuple[str, ...] = ("free-free", "fixed-free", "mid-fixed", "fixed-fixed")

#: support name -> names of the mesh boundaries it clamps (all three displacement components)
CLAMPED_BOUNDARIES: dict[str, tuple[str, ...]] = {
    "free-free": (),
    "fixed-free": ("end_right",),
    "mid-fixed": ("mid",),
    "fixed-fixed": ("end_left", "end_right"),
}

#: support name -> how the tuner force acts (only supports with a free end can be actuated)
ACTUATION: dict[str, str] = {
    "free-free": "squeeze: equal and opposite axial forces on the two end faces",
    "fixed-free": "push: axial force on the free left end face",
    "mid-fixed": "squeeze: equal and opposite axial forces on the two end faces",
}

#: Supports whose ends can carry the tuner.
ACTUATED_SUPPORTS: tuple[str, ...] = tuple(ACTUATION)
