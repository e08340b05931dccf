"""Per-episode random streams: geometry, target, noise and wind.

Each episode draws one 63-bit episode seed from its env's ``np_random`` and spawns four
independent generators from it (numpy's ``SeedSequence(seed).spawn(4)``): ``geometry``
(the initial state), ``target`` (manoeuvres), ``noise`` (pixel noise and missed
detections, drawn in blocks of :data:`NOISE_BLOCK` frames whatever the target's
visibility) and ``wind`` (the steady wind and the gusts, :mod:`uavtrack_env.wind`; drawn
only when the config has wind). The target's path, the noise sequence and the wind
therefore depend on the seed alone, never on the actions. A child's stream depends only on
its spawn key ``(k,)``, so the first three are the same as when three were spawned.

:func:`spawn_words` is numpy's SeedSequence hash written in int64 arithmetic so that the
compiled back end can run it (seeding a reset costs ~30 us in numpy's Python-level
``SeedSequence``); :func:`set_streams` then seeds existing PCG64 generators in place.
Both are tested equal to numpy's own ``SeedSequence`` for thousands of seeds.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

NOISE_BLOCK = 64
"""Frames of sensor-noise draws made at once from an env's noise stream."""


STREAMS = ("geometry", "target", "noise", "wind")
"""The per-episode streams, in spawn order (index k: spawn key ``(k,)``)."""


def spawn_streams(seed: int) -> tuple[np.random.Generator, ...]:
    """The :data:`STREAMS` generators of one episode seed (numpy's reference)."""
    return tuple(np.random.Generator(np.random.PCG64(c)) for c in np.random.SeedSequence(seed).spawn(len(STREAMS)))


_M32 = 0xFFFFFFFF
_PCG_MULT = (2549297995355413924 << 64) + 4865540595714422341
_M128 = (1 << 128) - 1


def spawn_words(seed: int, out: np.ndarray) -> np.ndarray:
    """``SeedSequence(seed).spawn(K)[k].generate_state(8, uint32)`` into ``out`` (K, 8) int64.

    numpy's SeedSequence hash (``numpy/random/bit_generator.pyx``: hashmix, mix, pool of
    4 words, spawn key ``(k,)``) on one 63-bit ``seed``, in int64 arithmetic masked to 32
    bits so that numba compiles it. Tested equal to numpy for thousands of seeds.
    """
    run = np.zeros(5, dtype=np.int64)
    x = seed
    for i in range(2):
        run[i] = x & _M32
        x = x >> 32
    h = 0x43B0D7E5
    pool = np.zeros(4, dtype=np.int64)
    for i in range(4):
        v = run[i] ^ h
        h = (h * 0x931E8875) & _M32
        v = (v * h) & _M32
        pool[i] = v ^ (v >> 16)
    for src in range(4):
        for dst in range(4):
            if src != dst:
                v = pool[src] ^ h
                h = (h * 0x931E8875) & _M32
                v = (v * h) & _M32
                v = v ^ (v >> 16)
                m = (0xCA01F9DD * pool[dst] - 0x4973F715 * v) & _M32
                pool[dst] = m ^ (m >> 16)
    for k in range(out.shape[0]):
        hk = h
        p = pool.copy()
        for dst in range(4):
            v = k ^ hk
            hk = (hk * 0x931E8875) & _M32
            v = (v * hk) & _M32
            v = v ^ (v >> 16)
            m = (0xCA01F9DD * p[dst] - 0x4973F715 * v) & _M32
            p[dst] = m ^ (m >> 16)
        hb = 0x8B51F9DD
        for i in range(8):
            v = p[i % 4] ^ hb
            hb = (hb * 0x58F38DED) & _M32
            v = (v * hb) & _M32
            out[k, i] = v ^ (v >> 16)
    return out


def set_streams(gens: Sequence[np.random.Generator], words: np.ndarray) -> Sequence[np.random.Generator]:
    """Seed the PCG64 generators ``gens`` from :func:`spawn_words` (``pcg64_set_seed``), in place."""
    for g, w in zip(gens, words.tolist(), strict=True):
        initstate = (w[1] << 96) | (w[0] << 64) | (w[3] << 32) | w[2]
        initseq = (w[5] << 96) | (w[4] << 64) | (w[7] << 32) | w[6]
        inc = ((initseq << 1) | 1) & _M128
        state = ((inc + initstate) * _PCG_MULT + inc) & _M128
        g.bit_generator.state = {
            "bit_generator": "PCG64",
            "state": {"state": state, "inc": inc},
            "has_uint32": 0,
            "uinteger": 0,
        }
    return gens
