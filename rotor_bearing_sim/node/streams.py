"""
A sample stream of the node: 100 kHz model columns -> decimated rows -> fixed-size blocks.

The stream starts after model step `start_step` (a multiple of the factor, so that its
samples lie on the grid of its rate); its decimated sample k (0-based) is the model output at
step start_step + (k + 1) * factor, time that step count times dt. Blocks hold
`block_samples` consecutive samples each; the sample times come from integer step counts,
so stamps never drift.
"""

from typing import List, Tuple

import numpy as np

from rotor_bearing_sim.core.decimation import Decimator


class BlockStream:
    """Decimate columns and cut the result into blocks of a fixed number of samples."""

    def __init__(self, factor: int, n_channels: int, block_samples: int, after_step: int,
                 n_sampled: int = 0):
        """
        Decimate `n_channels` columns by `factor` (the last `n_sampled` unfiltered).

        The stream takes the model outputs from the first multiple of `factor` at or after
        model step `after_step` on.
        """
        if block_samples < 1:
            raise ValueError(f'block_samples = {block_samples!r} is invalid: must be >= 1')
        self.decimator = Decimator(factor, n_channels, n_sampled=n_sampled)
        self.factor = int(factor)
        self.block_samples = int(block_samples)
        self.start_step = -(-int(after_step) // self.factor) * self.factor
        self._pending = np.empty((self.block_samples, n_channels))
        self._n_pending = 0
        self._next_sample = 0          # index of the first pending sample

    def step_of_sample(self, k: int) -> int:
        """Return the model step count at which decimated sample `k` is taken."""
        return self.start_step + (k + 1) * self.factor

    def push(self, columns: np.ndarray, first_step: int) -> List[Tuple[int, np.ndarray]]:
        """
        Feed model outputs (n, C) of steps first_step, first_step + 1, ...

        Return the completed blocks as (step of their first sample, rows).
        """
        skip = self.start_step + 1 - first_step      # outputs before the stream's start
        if skip > 0:
            columns = columns[skip:]
        rows = self.decimator.process(columns)
        blocks = []
        i = 0
        while i < rows.shape[0]:
            n = min(self.block_samples - self._n_pending, rows.shape[0] - i)
            self._pending[self._n_pending:self._n_pending + n] = rows[i:i + n]
            self._n_pending += n
            i += n
            if self._n_pending == self.block_samples:
                blocks.append(self._take())
        return blocks

    def flush(self) -> List[Tuple[int, np.ndarray]]:
        """Return the samples pending as a last, shorter block (empty list if none)."""
        return [self._take()] if self._n_pending else []

    def _take(self) -> Tuple[int, np.ndarray]:
        block = (self.step_of_sample(self._next_sample), self._pending[:self._n_pending].copy())
        self._next_sample += self._n_pending
        self._n_pending = 0
        return block
