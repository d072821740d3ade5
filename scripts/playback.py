#!/usr/bin/env python
"""Play a demo file back, like robosuite's playback_demonstrations_from_hdf5.py, headless.

    python scripts/playback.py DEMO.hdf5                       # set the recorded states one by one
    python scripts/playback.py RESULT.hdf5 --use-actions       # step the actions, print the replay error
    python scripts/playback.py DEMO.hdf5 --video OUT.mp4 [--camera NAME]

Rebuilds the env from the file's env_info (and, for an imitation result, the execution dynamics
it records), then either sets each recorded state (the box along the target in a video demo) or
steps the recorded actions from the first state and compares every state reached with the
recorded one. With --video every frame is rendered offscreen (the box green, the target ghost
red) into an MP4.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

# The project's matrices are 7x7: threaded BLAS only adds overhead (and steals the other core).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robosuite_push.cli import ArgumentParser, positive_int, run  # noqa: E402

#: Largest state difference that still counts as an exact replay.
REPLAY_TOLERANCE = 1e-6


def main() -> int:
    parser = ArgumentParser(prog="playback.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("demo", help="demo file (.hdf5): a video-derived target demo or an imitation result")
    parser.add_argument("--use-actions", action="store_true",
                        help="step the recorded actions instead of setting the states, and report the replay error")
    parser.add_argument("--video", help="render the playback offscreen to this .mp4")
    parser.add_argument("--camera", default=None,
                        help="camera for --video (default push_view: an oblique view framed on the path; "
                             "or frontview, agentview, birdview, sideview, ...)")
    parser.add_argument("--width", type=positive_int, default=640, help="video width in pixels (640)")
    parser.add_argument("--height", type=positive_int, default=480, help="video height in pixels (480)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --video file")
    args = parser.parse_args()

    import numpy as np

    from robosuite_push.demo.io import read_demo
    from robosuite_push.demo.playback import playback_env, replay_actions, replay_states
    from robosuite_push.errors import InputError
    from robosuite_push.outputs.video import VIEW_CAMERA, Mp4Writer, RunRenderer, render_env_kwargs

    if args.camera is not None and not args.video:
        raise InputError("--camera: only with --video")
    camera = args.camera or VIEW_CAMERA
    writer = None
    if args.video:
        video = Path(args.video)
        if video.exists() and not args.force:
            raise InputError(f"{video}: exists (use --force to overwrite)")
        writer = Mp4Writer(video)  # checks the suffix and the folder before any work
    demo = read_demo(args.demo)
    kind = demo.attrs.get("kind", "demo")
    runtime = render_env_kwargs(demo, camera, args.width, args.height) if writer else {}
    env = playback_env(demo, **runtime)
    size = env.sim.get_state().flatten().size
    if demo.states.shape[1:] != (size,) or len(demo.states) == 0:
        raise InputError(f"{args.demo}: states have shape {demo.states.shape}, the env's state has {size} values")
    if args.use_actions and demo.actions.shape[1:] != (env.action_dim,):
        raise InputError(f"{args.demo}: actions have shape {demo.actions.shape}, the env takes {env.action_dim}")

    renderer = RunRenderer(env, camera, args.width, args.height) if writer else None
    start = time.perf_counter()

    def play() -> np.ndarray | None:
        if not args.use_actions:
            replay_states(demo, env, on_frame=(lambda k: writer.write(renderer.render())) if writer else None)
            return None
        if writer:  # the first frame: the first state, before any action
            env.sim.set_state_from_flattened(demo.states[0])
            env.sim.forward()
            writer.write(renderer.render())
        return replay_actions(demo, env, on_step=(lambda k: writer.write(renderer.render())) if writer else None)

    if writer:
        with writer:
            errors = play()
    else:
        errors = play()
    seconds = time.perf_counter() - start

    what = f"{len(demo.actions)} actions" if args.use_actions else f"{len(demo.states)} states"
    print(f"{args.demo}: {kind} demo, played {what} in {seconds:.1f} s")
    if errors is not None:
        if len(errors):
            worst = int(np.argmax(errors))
            print(f"replay error: max |state - recorded| = {errors.max():.3g} (step {worst}), "
                  f"mean {errors.mean():.3g} over {len(errors)} steps")
            over = np.flatnonzero(errors > REPLAY_TOLERANCE)
            if len(over):
                note = (" (a target demo's states move the box kinematically and its actions only hold the "
                        "robot still, so its actions do not reproduce its states)" if kind != "imitation" else "")
                print(f"[warning] playback diverged beyond {REPLAY_TOLERANCE:g} from step {int(over[0])} on{note}")
        else:
            print("replay error: nothing to compare (one state)")
    if writer:
        print(f"wrote {writer.path} ({writer.frames} frames, {writer.size[0]}x{writer.size[1]}, "
              f"{writer.fps:g} fps, {writer.codec}, {writer.path.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    run(main)
