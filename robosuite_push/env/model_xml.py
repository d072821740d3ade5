"""The MJCF of the world a run happened in, for robosuite's and robomimic's own playback.

robosuite's ``playback_demonstrations_from_hdf5.py`` and robomimic's ``playback_dataset.py``
rebuild the world from a demo's ``model_file`` (``env.reset_from_xml_string(
env.edit_model_xml(model_file))``), not from ``env_info``. For an imitation result that world
is the execution env's, with the drawn box mass and box/table (and rod tip) friction, so
``model_file`` must compile to exactly that model. Three things stand in the way, each measured on the default demo:

- ``sim.model.get_xml()`` (MuJoCo's ``mj_saveLastXML``) writes 6 significant digits and drops
  robosuite's compiler flags (``inertiagrouprange="0 0"``: the visual geoms' ``mass="1e-8"``
  then count, and every free body gets heavier): 30 model fields differ after a recompile.
  :func:`model_xml` takes instead the MJCF robosuite itself compiled (``env.model.get_xml()``),
  whose numbers are Python's full-precision ``repr``: it recompiles to the same model, bit for bit.
- The drawn values are written into it: the box body gets an ``<inertial>`` element with the drawn
  mass and the nominal centre of mass, axes and inertia (robosuite's ``DynamicsModder`` changes
  ``body_mass`` only), and the box and table geoms (and a rod tip's) their drawn ``friction``, all
  at full precision.
- MuJoCo derives constants from the masses when it compiles (``body_invweight0``,
  ``dof_invweight0``, ``body_subtreemass``, ``dof_M0``; the constraint solver's regularisation
  of every contact uses the first two). The ``DynamicsModder`` changes ``body_mass`` after
  compiling and leaves them at the nominal mass; a model compiled with the drawn mass has them at
  the drawn one, and a replay of its actions ends with the box 12.5 mm off (seed 0). So the MJCF
  also records, as a ``<custom><numeric>`` per changed body, the mass its constants were derived
  at, and :meth:`PushBox._initialize_sim <robosuite_push.env.push_box.PushBox>` — which
  ``reset_from_xml_string`` calls — rederives them there (:func:`apply_constants_mass`).

The result: the model robosuite's and robomimic's playback build from ``model_file`` equals the
execution env's in every numeric field (``tests/test_env_model_xml.py``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

import mujoco
import numpy as np

#: ``<numeric>`` names ``PREFIX + body name``: the mass MuJoCo's derived constants are at.
CONSTANTS_MASS_PREFIX = "robosuite_push:constants_mass:"


def _text(values) -> str:
    """Numbers as MJCF text at full precision (``repr`` round-trips every float64)."""
    return " ".join(repr(float(v)) for v in np.atleast_1d(values))


def _named(root: ET.Element, tag: str, name: str) -> ET.Element:
    for element in root.iter(tag):
        if element.get("name") == name:
            return element
    raise ValueError(f"the MJCF has no {tag} named {name!r}")


def model_xml(env) -> str:
    """The MJCF that ``env`` (a robosuite env, unwrapped) compiled, full precision, with its
    compiler flags: recompiled, it gives the same model bit for bit."""
    return env.model.get_xml()


def execution_model_xml(env_info: dict[str, Any], dynamics: dict[str, Any] | None, env=None) -> str:
    """The MJCF of the world a run was executed in.

    Args:
        env_info: the run's ``robosuite.make`` kwargs (builds the nominal PushBox).
        dynamics: the run's ``execution_dynamics`` (:func:`~robosuite_push.env.execution.
            make_execution_env`): ``nominal`` and ``drawn`` box mass (kg) and box, table and
            (a tip's) rod friction (sliding, torsional, rolling); ``None``: the nominal world.
        env: an unwrapped PushBox built from ``env_info`` to read the MJCF and the box's
            inertial frame from, in any state, its dynamics drawn or not (e.g. the run's
            execution env; only masses and frictions are drawn, and they are written from
            ``dynamics``); ``None``: one is built here (≈ 0.3 s) and closed.

    Returns:
        MJCF text whose compile, through PushBox's ``reset_from_xml_string``, equals the
        execution env's model in every numeric field (see the module docstring).
    """
    from robosuite_push.env.factory import make_env

    own = env is None
    env = make_env(env_info) if own else env
    try:
        xml = model_xml(env)
        if dynamics is None:
            return xml
        root = ET.fromstring(xml)
        model = env.sim.model._model
        drawn, nominal = dynamics["drawn"], dynamics["nominal"]
        body_id = env.box_body_id
        body_name = model.body(body_id).name
        body = _named(root, "body", body_name)
        for old in body.findall("inertial"):
            body.remove(old)
        body.insert(0, ET.Element("inertial", pos=_text(model.body_ipos[body_id]),
                                  quat=_text(model.body_iquat[body_id]), mass=_text(drawn["box_mass"]),
                                  diaginertia=_text(model.body_inertia[body_id])))
        for geom_id, key in ((env.box_geom_id, "box_friction"), (env.table_geom_id, "table_friction"),
                             (env.rod_geom_id, "rod_friction")):
            if key in drawn:
                _named(root, "geom", model.geom(geom_id).name).set("friction", _text(drawn[key]))
        custom = root.find("custom")
        if custom is None:
            custom = ET.SubElement(root, "custom")
        ET.SubElement(custom, "numeric", name=CONSTANTS_MASS_PREFIX + body_name, size="1",
                      data=_text(nominal["box_mass"]))
        return ET.tostring(root, encoding="unicode")
    finally:
        if own:
            env.close()


def without_visual_meshes(xml: str) -> str:
    """``xml`` with its visual mesh geoms (a ``mesh`` and no collisions: ``contype`` and
    ``conaffinity`` 0) made 1 mm spheres, and without the meshes only they used.

    What a world that is never rendered need not compile: the Panda's visual meshes are 37 MB of
    OBJ, ≈ 1 s to parse in a process's first compile, 0.16 s in each later one. They carry no
    mass (robosuite's ``inertiagrouprange="0 0"`` leaves group-1 geoms out of the inertia), and
    the geoms stay, names and ids as they were (robosuite maps them for segmentation): the model
    steps exactly as the full one, bit for bit (``tests/test_env_model_xml.py``).
    """
    root = ET.fromstring(xml)
    emptied = False
    for geom in root.find("worldbody").iter("geom"):
        if geom.get("mesh") and geom.get("contype") == "0" and geom.get("conaffinity") == "0":
            del geom.attrib["mesh"]
            geom.set("type", "sphere")
            geom.set("size", "0.001")
            emptied = True
    if not emptied:
        return xml
    used = {g.get("mesh") for g in root.iter("geom")}
    for asset in root.iter("asset"):
        for mesh in [m for m in asset if m.tag == "mesh" and m.get("name") not in used]:
            asset.remove(mesh)
    return ET.tostring(root, encoding="unicode")


def apply_constants_mass(model: mujoco.MjModel, data: mujoco.MjData) -> bool:
    """Rederive the mass-dependent constants of a freshly compiled ``model`` at the masses its
    MJCF records (:data:`CONSTANTS_MASS_PREFIX` numerics), keeping the bodies' own masses: the
    state robosuite's ``DynamicsModder`` leaves a model in. Returns whether any was recorded.

    Raises:
        ValueError: a record names no body of the model, or is not one positive number.
    """
    recorded: dict[int, float] = {}
    for i in range(model.nnumeric):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i) or ""
        if not name.startswith(CONSTANTS_MASS_PREFIX):
            continue
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name[len(CONSTANTS_MASS_PREFIX):])
        values = model.numeric_data[model.numeric_adr[i]: model.numeric_adr[i] + model.numeric_size[i]]
        if body < 0 or len(values) != 1 or not np.isfinite(values[0]) or values[0] <= 0:
            raise ValueError(f"model numeric {name!r}: expected one positive mass of a body of the model")
        recorded[body] = float(values[0])
    if not recorded:
        return False
    masses = {body: float(model.body_mass[body]) for body in recorded}
    for body, mass in recorded.items():
        model.body_mass[body] = mass
    mujoco.mj_setConst(model, data)
    for body, mass in masses.items():
        model.body_mass[body] = mass
    return True
