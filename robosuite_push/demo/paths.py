"""Planar target paths made without a video: test cases for curved pushes.

Each function returns ``(times (T,), poses (T, 7))`` in the world frame at ``rate_hz``: the box
rests on the table, its x axis along the path's tangent (so the box turns with the path), and
it moves with a minimum-jerk progress profile (at rest at both ends, like a person's push).
"""

from __future__ import annotations

import numpy as np

from robosuite_push.config import SceneConfig


def minimum_jerk(n: int) -> np.ndarray:
    """(n,) progress from 0 to 1, ``10s³ − 15s⁴ + 6s⁵`` on a uniform grid."""
    s = np.linspace(0.0, 1.0, n)
    return s**3 * (10 - 15 * s + 6 * s**2)


def _poses(xy: np.ndarray, yaw: np.ndarray, z: float) -> np.ndarray:
    return np.column_stack([xy, np.full(len(yaw), z), np.cos(yaw / 2), np.zeros((len(yaw), 2)), np.sin(yaw / 2)])


def _tangent_yaw(xy: np.ndarray) -> np.ndarray:
    d = np.gradient(xy, axis=0)
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


def _dense(n: int) -> np.ndarray:
    return np.linspace(0.0, 1.0, 50 * n)


def s_curve(scene: SceneConfig, start=(-0.15, -0.25), length: float = 0.5, amplitude: float = 0.04,
            duration: float = 7.0, rate_hz: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """An S: ``length`` metres along +y with one full sine period of lateral ``amplitude`` metres.

    The tangent turns by ±atan(2π·amplitude/length) (±27° by default), ~108° in total.
    """
    n = int(round(duration * rate_hz)) + 1
    u = _dense(n)
    path = np.column_stack([start[0] + amplitude * np.sin(2 * np.pi * u), start[1] + length * u])
    return _along(path, n, rate_hz, scene)


def arc(scene: SceneConfig, start=(-0.25, -0.2), radius: float = 0.25, turn_deg: float = 90.0,
        duration: float = 7.0, rate_hz: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """A circular arc starting along +y and turning right (clockwise) by ``turn_deg`` degrees."""
    n = int(round(duration * rate_hz)) + 1
    phi = np.pi - np.deg2rad(turn_deg) * _dense(n)
    centre = np.array([start[0] + radius, start[1]])
    path = centre + radius * np.column_stack([np.cos(phi), np.sin(phi)])
    return _along(path, n, rate_hz, scene)


def l_turn(scene: SceneConfig, start=(-0.15, -0.25), first: float = 0.15, second: float = 0.15,
           leg_duration: float = 3.0, pause: float = 1.0, rate_hz: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """An L the box does not turn on: ``first`` metres along +y, a rest of ``pause`` seconds,
    then ``second`` metres along +x, each leg at minimum jerk; the box's x axis stays along +y.

    A pusher behind one face cannot do it: the second leg is sideways for that face, so the
    pusher has to re-contact another one (``--switch-faces``).
    """
    n_leg, n_pause = int(round(leg_duration * rate_hz)), int(round(pause * rate_hz))
    s = minimum_jerk(n_leg + 1)
    start = np.asarray(start, dtype=float)
    corner = start + [0.0, first]
    xy = np.concatenate([start + np.outer(s, [0.0, first]), np.repeat(corner[None], n_pause, axis=0),
                         corner + np.outer(s[1:], [second, 0.0])])
    yaw = np.full(len(xy), np.pi / 2)
    return np.arange(len(xy)) / rate_hz, _poses(xy, yaw, scene.box_rest_z())


def _along(path: np.ndarray, n: int, rate_hz: float, scene: SceneConfig) -> tuple[np.ndarray, np.ndarray]:
    """Sample a densely given path at minimum-jerk progress by arc length."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arclen = np.concatenate([[0.0], np.cumsum(seg)])
    yaw = _tangent_yaw(path)
    s = minimum_jerk(n) * arclen[-1]
    xy = np.column_stack([np.interp(s, arclen, path[:, 0]), np.interp(s, arclen, path[:, 1])])
    return np.arange(n) / rate_hz, _poses(xy, np.interp(s, arclen, yaw), scene.box_rest_z())
