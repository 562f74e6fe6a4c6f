"""Batched iterative solvers in rounds: each element of a batch iterates until it is done or has
spent its budget, and the batch's cost follows the mean number of iterations, not the maximum.

A ``jax.vmap`` of a while loop runs until its slowest element and costs every element an
iteration meanwhile: for IK, where most targets converge in about ten iterations and a few need
the whole budget of a hundred, that is a tenfold waste. Here the batch is worked in rounds: each
round gathers the ``width`` unfinished elements that have spent the fewest iterations, runs them
up to ``ROUND_ITERATIONS`` more (a vmapped while loop, each element stopping when done) and
scatters them back. Every element's iterations are exactly those it would spend alone, and one
loop body serves every round (one compile).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import jax
import jax.numpy as jnp

D = TypeVar("D")
S = TypeVar("S")

ROUND_ITERATIONS = 8  # iterations per round
ROUND_SHARE = 8  # a round takes ceil(B / ROUND_SHARE) elements
# On an accelerator a round takes at least this many elements (while the batch has them): an
# eighth of a small batch would leave most of its cores idle.
MIN_ACCELERATOR_WIDTH = 16384


def round_width(batch: int, backend: str | None = None) -> int:
    """Elements per round for a batch of ``batch`` on ``backend`` (default: JAX's default)."""
    width = -(-batch // ROUND_SHARE)
    if (backend or jax.default_backend()) != "cpu":
        width = max(width, min(batch, MIN_ACCELERATOR_WIDTH))
    return width


def iterate_in_rounds(
    iterate: Callable[[D, S], S],
    done: Callable[[S], jax.Array],
    data: D,
    state: S,
    max_iters,
) -> tuple[S, jax.Array]:
    """Iterate every element of a batch until ``done`` or ``max_iters`` iterations.

    Args:
      iterate: (data_i, state_i) -> state_i, one iteration of one element.
      done: state_i -> bool scalar, the element has finished.
      data: pytree with leading axis B, fixed during the iterations (gathered with the state).
      state: pytree with leading axis B.
      max_iters: the budget per element (an int or a traced int32 scalar).

    Returns:
      (state, iterations (B,) int32): the final states and the iterations each element spent.
    """
    B = jax.tree.leaves(state)[0].shape[0]
    width = round_width(B)

    def advance(data, state, it, iterations):  # up to `iterations` more per element
        def one(d, s, it):
            stop = jnp.minimum(it + iterations, max_iters)

            def cond(c):
                return (c[0] < stop) & ~done(c[1])

            def body(c):
                return c[0] + 1, iterate(d, c[1])

            it, s = jax.lax.while_loop(cond, body, (it, s))
            return s, it

        return jax.vmap(one)(data, state, it)

    it = jnp.zeros((B,), jnp.int32)
    if width >= B:  # the whole batch at once
        return advance(data, state, it, max_iters)

    def unfinished(state, it):
        return (it < max_iters) & ~jax.vmap(done)(state)

    def round_(carry):
        state, it = carry
        # unfinished elements by iterations spent (stable: ties in batch order), the others last
        order = jnp.where(unfinished(state, it), it, jnp.iinfo(jnp.int32).max)
        idx = jnp.argsort(order, stable=True)[:width]
        sub = jax.tree.map(lambda x: x[idx], (data, state, it))
        sub_state, sub_it = advance(*sub, ROUND_ITERATIONS)
        state = jax.tree.map(lambda x, y: x.at[idx].set(y), state, sub_state)
        return state, it.at[idx].set(sub_it)

    return jax.lax.while_loop(lambda c: jnp.any(unfinished(*c)), round_, (state, it))
