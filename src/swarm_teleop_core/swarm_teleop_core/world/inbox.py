"""Forces entering the world: validated, bounded (Assumption 2 for the operator), resolved."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import smallvec


def clip_force(force: np.ndarray, bound: float) -> np.ndarray:
    """Saturate |f| at ``bound`` keeping its direction (Assumption 2 where f enters)."""
    force = np.asarray(force, dtype=float)
    magnitude = float(np.linalg.norm(force))
    return force * (bound / magnitude) if magnitude > bound else force


@dataclass(frozen=True)
class Received:
    """What became of one offered force."""

    valid: bool  # finite and not stamped after the current step
    kept: bool  # stored as the sender's force (not older than what it holds)
    # (kind, text): kind is 'non_finite', 'future', 'clipped' or 'conflict'
    warnings: tuple[tuple[str, str], ...] = ()


class ForceInbox:
    """The newest force and its stamp [ns] for each sender (-1: none yet).

    ``bounds[k]`` is where sender k's force is clipped (slaves: the control-force bound,
    the operator: f_bar). ``names[k]`` names it in warnings (its topic).
    """

    def __init__(self, bounds: np.ndarray, dim: int, names: list[str]) -> None:
        self.bounds = np.asarray(bounds, dtype=float)
        self.names = names
        self.forces = np.zeros((len(self.bounds), dim))
        self.stamps = np.full(len(self.bounds), -1, dtype=np.int64)

    def offer(self, sender: int, t: int, force: np.ndarray, now: int) -> Received:
        """Take sender's force stamped t while the world is at step time ``now``.

        Non-finite or future-stamped forces are rejected; magnitudes above the bound are
        clipped; an older stamp than the one held is ignored; two different forces for one
        stamp (two publishers) resolve to the weaker."""
        topic = self.names[sender]
        force = np.asarray(force, dtype=float)
        if not smallvec.finite(force):
            return Received(False, False, (('non_finite', f'{topic}: ignored a non-finite '
                                                          'force'),))
        if t > now:
            return Received(False, False, (('future', f'{topic}: ignored a force stamped '
                                                      f'{t / 1e9:.3f} s, after the current '
                                                      f'step ({now / 1e9:.3f} s)'),))
        warnings = []
        bound = float(self.bounds[sender])
        magnitude = smallvec.norm(force)
        if magnitude > bound * (1 + 1e-9):
            warnings.append(('clipped', f'{topic}: |f| = {magnitude:.4g} clipped '
                                        f'to {bound:g}'))
            force = clip_force(force, bound)
        held_t, held = int(self.stamps[sender]), self.forces[sender]
        if t < held_t:
            return Received(True, False, tuple(warnings))
        if t == held_t and not np.allclose(force, held):
            warnings.append(('conflict', f'{topic}: two different forces for t = '
                                         f'{t / 1e9:.3f} s (more than one publisher?); '
                                         'applying the weaker'))
            if smallvec.norm(force) >= smallvec.norm(held):
                force = held
        self.forces[sender], self.stamps[sender] = force, t
        return Received(True, True, tuple(warnings))
