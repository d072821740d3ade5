"""The execution env: the same task with different dynamics, standing for the real world.

It is robosuite's ``DomainRandomizationWrapper`` with dynamics randomization only: the box's
mass and the box's and table's friction — and the rod tip's, when the rod has one of its own
(``pusher_friction``) — are scaled by factors drawn once per run (seeded) and then held. The
search env keeps the nominal values, so the search never sees the true ones. (A tip's friction
against an unknown box is no better known than the box's own: a PTFE tip on cardboard is
0.1–0.2.)

Two quirks of the wrapper (DESIGN.md) are handled here: its ``DynamicsModder`` draws from the
*global* ``np.random`` whatever its seed, so the draw runs under a temporarily seeded global
state; and it would re-randomize on every step, so ``randomize_every_n_steps=0`` and no
``randomize_on_reset``.
"""

from __future__ import annotations

import contextlib
from typing import Any, Iterator

import numpy as np
from robosuite.wrappers import DomainRandomizationWrapper

from robosuite_push.config import GapConfig
from robosuite_push.env.cloning import StateCloningWrapper
from robosuite_push.env.factory import make_env, unwrap


@contextlib.contextmanager
def _seeded_global_numpy(seed: int) -> Iterator[None]:
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def has_tip(env) -> bool:
    """Whether the rod of ``env`` has a tip of its own friction (``pusher_friction``): then the
    rod–box contact slides with the rod's coefficient, and the gap perturbs it."""
    return unwrap(env).pusher_friction is not None


def perturbed_parameters(tipped: bool) -> tuple[str, ...]:
    """Names of the dynamics parameters the gap draws, for a rod with a tip (``tipped``) or
    without: the keys :func:`read_dynamics` records beside the derived ``contact_friction``.
    A result whose drawn dynamics lack one of them was made by an older gap."""
    return ("box_mass", "box_friction", "table_friction") + (("rod_friction",) if tipped else ())


def read_dynamics(env) -> dict[str, Any]:
    """The dynamics parameters the gap perturbs (:func:`perturbed_parameters`), as JSON-able
    values (SI units), and the box–table ``contact_friction`` they make."""
    env = unwrap(env)
    model = env.sim.model
    dynamics = {
        "box_mass": float(model.body_mass[env.box_body_id]),
        "box_friction": [float(v) for v in model.geom_friction[env.box_geom_id]],
        "table_friction": [float(v) for v in model.geom_friction[env.table_geom_id]],
        # MuJoCo combines two geoms' friction by the maximum: this is what the box slides with.
        "contact_friction": float(max(model.geom_friction[env.box_geom_id][0], model.geom_friction[env.table_geom_id][0])),
    }
    if has_tip(env):
        dynamics["rod_friction"] = [float(v) for v in model.geom_friction[env.rod_geom_id]]
    return dynamics


def apply_dynamics(env, dynamics: dict[str, Any]) -> None:
    """Set the box mass, the box/table friction and (if recorded) the rod tip's friction of
    ``env`` to recorded values (e.g. on replay)."""
    env = unwrap(env)
    model = env.sim.model
    model.body_mass[env.box_body_id] = dynamics["box_mass"]
    model.geom_friction[env.box_geom_id] = dynamics["box_friction"]
    model.geom_friction[env.table_geom_id] = dynamics["table_friction"]
    if "rod_friction" in dynamics:
        model.geom_friction[env.rod_geom_id] = dynamics["rod_friction"]
    env.sim.forward()


def make_execution_env(
    info: dict[str, Any], gap: GapConfig | None, seed: int, **runtime: Any
) -> tuple[StateCloningWrapper, dict[str, Any]]:
    """Build the execution env and draw its dynamics once.

    Args:
        info: the run's ``env_info`` (:func:`~robosuite_push.env.factory.env_info`).
        gap: how far the dynamics may differ; ``None`` for none (debugging only).
        seed: seeds the draw.
        runtime: passed on to :func:`~robosuite_push.env.factory.make_env` (e.g.
            ``visual_meshes=True``; the draw does not depend on them).

    Returns:
        env: ``StateCloningWrapper(DomainRandomizationWrapper(PushBox))``, reset, dynamics drawn.
        dynamics: nominal and drawn values, the factors, the gap and the seed (JSON-able).
    """
    base = make_env(info, **runtime)
    nominal = read_dynamics(base)
    if gap is None:
        return StateCloningWrapper(base), {"gap": None, "seed": seed, "nominal": nominal, "drawn": nominal,
                                           "factors": _factors(nominal, nominal)}
    inner = base
    geoms = [inner.sim.model.geom_id2name(inner.box_geom_id), "table_collision"]
    if has_tip(inner):  # last, so that the box's and the table's draws are those of a rod without one
        geoms.append(inner.sim.model.geom_id2name(inner.rod_geom_id))
    randomized = DomainRandomizationWrapper(
        base,
        seed=seed,
        randomize_color=False,
        randomize_camera=False,
        randomize_lighting=False,
        randomize_dynamics=True,
        dynamics_randomization_args={
            "body_names": [inner.box.root_body],
            "geom_names": geoms,
            "randomize_mass": gap.mass_ratio > 0,
            "mass_perturbation_ratio": gap.mass_ratio,
            "randomize_friction": gap.friction_ratio > 0,
            "friction_perturbation_ratio": gap.friction_ratio,
            **{k: False for k in (
                "randomize_density", "randomize_viscosity", "randomize_position", "randomize_quaternion",
                "randomize_inertia", "randomize_solref", "randomize_solimp", "randomize_stiffness",
                "randomize_frictionloss", "randomize_damping", "randomize_armature")},
        },
        randomize_on_reset=False,
        randomize_every_n_steps=0,
    )
    with _seeded_global_numpy(seed):
        randomized.randomize_domain()
    drawn = read_dynamics(randomized)
    dynamics = {
        "gap": {"mass_ratio": gap.mass_ratio, "friction_ratio": gap.friction_ratio},
        "seed": seed,
        "nominal": nominal,
        "drawn": drawn,
        "factors": _factors(nominal, drawn),
    }
    return StateCloningWrapper(randomized), dynamics


def _factors(nominal: dict[str, Any], drawn: dict[str, Any]) -> dict[str, Any]:
    """Drawn over nominal for each perturbed parameter (a friction by its sliding coefficient)."""
    return {key: (drawn[key] / nominal[key] if key == "box_mass" else drawn[key][0] / nominal[key][0])
            for key in perturbed_parameters("rod_friction" in nominal)}
