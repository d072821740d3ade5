"""What every command-line script shares: one-line errors with exit status 2."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
from typing import Callable, NoReturn

from robosuite_push.errors import InputError, request_interrupt

#: Exit status for a user's mistake (bad file, bad option).
EXIT_INPUT = 2
#: The ``--method`` names: ``auto`` and :data:`robosuite_push.search.methods.METHODS` (kept here,
#: so that a script's ``--help`` does not import robosuite).
METHOD_NAMES = ("auto", "mpc", "plan", "paper", "cem", "cma", "baseline")
#: Each method's own candidates per step, for ``--samples``' help (kept here for the same
#: reason; a test holds it to :data:`robosuite_push.search.methods.DEFAULT_SAMPLES`).
SAMPLES_HELP = "the method's own: mpc 32 sequences, plan 22, paper 32, cem/cma 100"
#: ``--switch-keep-angle``'s help, its default in degrees (kept here for the same reason; a test
#: holds it to :attr:`robosuite_push.control.faces.FaceSwitching.keep_angle`).
KEEP_ANGLE_HELP = "the pushed face is kept while the wanted motion is within this angle of it (47)"
#: ``--switch-place-gain``'s help (a test holds it to
#: :attr:`robosuite_push.control.faces.FaceSwitching.place_gain`).
PLACE_GAIN_HELP = ("where on a new face the rod lands, as a fraction of the offset the path's motion wants of the "
                   "quasi-static model, in [0, 1] (0.7; 0: the face's centre)")
#: ``--switch-round``'s help (a test holds it to
#: :attr:`robosuite_push.control.faces.FaceSwitching.go_round` and ``ApproachSettings.far_reach``).
SWITCH_ROUND_HELP = ("a re-contact that would pass over the box more than 0.75 m from the robot's base goes round it "
                     "at pushing height (on)")
#: ``--switch-at-end``'s help (a test holds it to :attr:`robosuite_push.control.faces.FaceSwitching.at_end`).
SWITCH_AT_END_HELP = ("at the path's end (--switch-end-radius), the face may also change to one whose staging point "
                      "is more than 0.75 m from the robot's base (off)")
#: ``--switch-end-radius``'s help (a test holds it to
#: :attr:`robosuite_push.control.faces.FaceSwitching.end_radius`).
SWITCH_END_RADIUS_HELP = ("the path's end, where the face changes only to one within reach, starts where every target "
                          "left lies within this of the last one, or at the path's final rest (10; 0: at the final rest)")
#: ``--switch-lookahead``'s help (a test holds it to :data:`robosuite_push.run.SWITCH_LOOKAHEAD`).
LOOKAHEAD_HELP = "control steps ahead the face switch looks at the path (1 with mpc, 3 with the others)"
#: ``--mpc-horizon``'s help (a test holds it to :attr:`robosuite_push.search.mpc.RideMPC.horizon`).
MPC_HORIZON_HELP = "control steps each of mpc's ride sequences spans (3)"
#: ``--mpc-decay``'s help (a test holds it to :attr:`robosuite_push.search.mpc.RideMPC.decay`).
MPC_DECAY_HELP = "fraction of the box's error to the path that mpc's aims leave a control step on, in [0, 1) (0.5)"
#: ``--mpc-backoff``'s help (a test holds it to :attr:`robosuite_push.search.mpc.RideMPC.plan_backoff`).
MPC_BACKOFF_HELP = ("mpc plans a push the rod leaves the face after with the back-off that follows, scored where the "
                    "target waits (on)")
#: ``--mpc-contact-weight``'s help (a test holds it to :attr:`robosuite_push.search.mpc.RideMPC.w_contact`).
MPC_CONTACT_HELP = ("metres of mpc's cost per metre its rod ends a sequence from where on the face the path's motion "
                    "wants it, ≥ 0 (0.3; 0: none)")
#: ``--pusher-friction``'s help.
PUSHER_FRICTION_HELP = ("the rod tip's sliding friction against the box, e.g. 0.1 for PTFE, drawn by the gap as the "
                        "box's is (default: no tip, the box's own, 0.5 nominal)")


class ArgumentParser(argparse.ArgumentParser):
    """argparse, but a bad option is one line (``prog: --samples: must be positive``), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def default_workers(cap: int = 8) -> int:
    """Search workers by default: the cores this process may run on, at most ``cap``."""
    return max(1, min(cap, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1))


def _int_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer ≥ 1."""
    return _int_at_least(text, 1)


def non_negative_int(text: str) -> int:
    """argparse type: an integer ≥ 0."""
    return _int_at_least(text, 0)


def non_negative_float(text: str) -> float:
    """argparse type: a finite number ≥ 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0.0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number ≥ 0, got {text}")
    return value


def was_interrupted(err: BaseException) -> bool:
    """Whether ``err`` is, or was caused by, a :class:`KeyboardInterrupt` (Ctrl-C, SIGTERM).

    A signal that lands while numba is inside one of its own Python helpers (it unpickles
    constants on a compiled function's first calls) comes out as a ``SystemError`` whose cause
    is the ``KeyboardInterrupt``."""
    seen: set[int] = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def run(main: Callable[[], int | None], teardown: bool = True) -> NoReturn:
    """Run a script's ``main``: an :class:`InputError` becomes one line on stderr and exit 2.

    ``teardown=False``: once ``main`` has returned, the process ends at once (``os._exit``,
    after flushing stdout, stderr and the logs) instead of tearing the interpreter down: with
    robosuite, numba's compiled code and a run's MuJoCo worlds loaded that takes ≈ 0.45 s and
    does nothing a script needs. Only for a ``main`` that closes what it opens (files, pools,
    processes) itself; atexit handlers do not run.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    # SIGTERM (a scheduler stopping the job) ends the run the way Ctrl-C does; both are also
    # remembered, in case their exception lands in a finalizer, where Python drops it.
    signal.signal(signal.SIGTERM, request_interrupt)
    signal.signal(signal.SIGINT, request_interrupt)
    try:
        status = main()
    except InputError as err:
        prog = os.path.basename(sys.argv[0])
        print(f"{prog}: error: {err}", file=sys.stderr)
        sys.exit(EXIT_INPUT)
    except BaseException as err:
        if not was_interrupted(err) or isinstance(err, SystemExit):
            raise
        print(f"{os.path.basename(sys.argv[0])}: interrupted", file=sys.stderr)
        sys.exit(130)
    if not teardown:
        sys.stdout.flush()
        sys.stderr.flush()
        logging.shutdown()
        os._exit(status or 0)
    sys.exit(status or 0)
