"""What identifies a scene's run and its bed: the keys of run directories, sweep rows and the bed cache.

A run is named by :func:`key`: a hash of :data:`SCHEMA_VERSION` and the values the run
uses, every choice resolved (the box's height and number of grains, the time step and the
fluid's schedule of :func:`sedtrans.numerics.resolve`), so two scenes that render the same
run have the same key however they were written, and no field is left out or treated
apart.  When what makes a run changes for scenes already run (a knob retired, a scheme
changed), :data:`SCHEMA_VERSION` goes up once: every key changes with it, and a run
directory made under another schema is refused by name (:func:`mismatch`) rather than
resumed.

The settled bed is named by :func:`bed_key`, from the values the dry bed depends on
(:func:`bed_dict`); it does not carry the schema version, so a bed cache stays valid until
the bed's own parameters change (the bed's generation is versioned apart, by
:data:`sedtrans.bed.LAYOUT_VERSION` and the hash of its decks).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json

__all__ = ["SCHEMA_VERSION", "SCHEMA_CHANGES", "ADDED_FIELDS", "key", "bed_key", "bed_dict", "scene_values", "record",
           "schema_mismatch", "mismatch"]

#: Version of the scene identity.  1: the keys made before the identity had a version (they
#: left parameters added later out at their default).  2: the held-fluid knobs retired
#: (fluid_forces_every, fluid_follow, fluid_hold_order, fluid_sample_offset), the samples
#: offset by the hold whenever the hold is longer than one step and shorter than the sample
#: interval (a hold given in a scene was sampled on the multiples before), and the key a hash
#: of this version and the resolved values (with the forcing and the fluid's inertia, steady
#: and off by default).
SCHEMA_VERSION = 2
#: What changed at each version, for the message that refuses an older run directory.
SCHEMA_CHANGES = {2: "the held-fluid knobs were retired and the fix offsets the samples of every hold by itself"}

#: Fields added after schema 2: name -> the value the key takes, or None while the field does
#: not act (then it is left out, so that the key of every scene made before it is unchanged).
ADDED_FIELDS = {"fluctuations": lambda scene: True if scene.fluctuations else None,
                "fluctuation_seed": lambda scene: scene.fluctuation_seed if scene.fluctuations else None,
                "lid": lambda scene: True if scene.has_lid else None}

#: The physical scene as a run sees it: the bed's depth and the box height resolved into the
#: number of grains and the box height (bed_grains overrides bed_depth; height None is chosen).
_RESOLVED_BOX = ("n_grains", "box_height")
_BED_FIELDS = ("stiffness", "damping", "friction", "tangential_stiffness", "tangential_damping",
               "polydispersity", "geometry", "length", "width", "steps_per_contact", "seed", "bed_unit")


def _hash(values: dict) -> str:
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:16]


def scene_values(scene) -> dict:
    """The physical values a run of ``scene`` uses (every field of the physical scene, with
    ``bed_depth``, ``bed_grains`` and ``height`` resolved into ``n_grains`` and ``box_height``;
    the :data:`ADDED_FIELDS` only where they act)."""
    values = {f.name: getattr(scene, f.name) for f in dataclasses.fields(scene)
              if f.name not in ("numerics", "bed_depth", "bed_grains", "height", *ADDED_FIELDS)}
    values.update({name: v for name, value in ADDED_FIELDS.items() if (v := value(scene)) is not None})
    values.update({name: getattr(scene, name) for name in _RESOLVED_BOX})
    return values


def key(scene) -> str:
    """Identity of a scene's run (run directories, sweep rows): a hash of the schema version,
    :func:`scene_values` and the resolved numerics (:func:`sedtrans.numerics.resolve`)."""
    return _hash({"schema": SCHEMA_VERSION, "scene": scene_values(scene),
                  "numerics": dataclasses.asdict(scene.resolved)})


def bed_dict(scene) -> dict:
    """The parameters the settled bed depends on (it is prepared dry, so no fluid)."""
    flat = scene.to_dict()
    d = {k: flat[k] for k in _BED_FIELDS}
    d.update({name: getattr(scene, name) for name in _RESOLVED_BOX})
    return d


def bed_key(scene) -> str:
    """Cache key of the settled bed (:func:`bed_dict`)."""
    return _hash(bed_dict(scene))


def record(scene) -> dict:
    """What a run directory records of its scene: the schema version, the key and the scene's values."""
    return {"schema": SCHEMA_VERSION, "key": key(scene), "scene": scene.to_dict()}


def schema_mismatch(stored: dict) -> str | None:
    """Why a stored :func:`record` (a run directory's ``scene.json``) was made under another
    schema than :data:`SCHEMA_VERSION` (named, with what changed since), or None."""
    version = stored.get("schema", 1)
    if version == SCHEMA_VERSION:
        return None
    why = SCHEMA_CHANGES.get(SCHEMA_VERSION, "") if version < SCHEMA_VERSION else ""
    return (f"holds a run made under scene-identity schema {version}, and this sedtrans uses schema "
            f"{SCHEMA_VERSION}" + (f" ({why})" if why else ""))


def mismatch(stored: dict, current: dict) -> str | None:
    """Why a stored :func:`record` is not the run of ``current`` (another :func:`record`), or
    None when it is: made under another schema (:func:`schema_mismatch`), or a run of another scene."""
    older = schema_mismatch(stored)
    if older:
        return f"{older}: it is not resumed (use another --out, or delete the directory to run the scene again)"
    if stored.get("key") != current["key"]:
        return f"holds a run of another scene ({stored.get('scene')}); use another --out"
    return None
