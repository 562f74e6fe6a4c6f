import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.kinematics import rounds


def test_every_element_spends_exactly_its_own_iterations():
    goal = jnp.asarray(np.random.default_rng(0).integers(0, 50, 37), jnp.int32)

    def run(goal, max_iters):
        # the state carries its goal, so that `done` sees it
        state = (jnp.zeros_like(goal), goal)
        return rounds.iterate_in_rounds(
            lambda _, s: (s[0] + 1, s[1]), lambda s: s[0] >= s[1], goal, state, max_iters
        )

    for max_iters in (0, 7, 30, 100):
        (count, _), it = jax.jit(run)(goal, jnp.int32(max_iters))
        expected = np.minimum(np.asarray(goal), max_iters)
        np.testing.assert_array_equal(it, expected)
        np.testing.assert_array_equal(count, expected)


def test_a_single_element_and_the_round_width():
    (count, _), it = rounds.iterate_in_rounds(
        lambda _, s: (s[0] + 1, s[1]),
        lambda s: s[0] >= s[1],
        None,
        (jnp.zeros((1,), jnp.int32), jnp.full((1,), 12, jnp.int32)),
        100,
    )
    assert int(it[0]) == 12 == int(count[0])
    assert rounds.round_width(1000, "cpu") == 125
    assert rounds.round_width(1000, "gpu") == 1000
    assert rounds.round_width(10**6, "gpu") == 125_000
