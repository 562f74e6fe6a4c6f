# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # jaxgrasp kinematics tour
# FK, Jacobian, IK and gradients on the robots of the four papers. This notebook only imports
# jaxgrasp; the algorithms live in the library. Run it as a script
# (`python notebooks/kinematics_tour.py`) or open it with jupytext.

# %%
import jax
import jax.numpy as jnp
import numpy as np

import jaxgrasp as jg

chain = jg.robots.load("edo")  # paper D's e.DO with its 132 mm gripper TCP
q = jnp.array([0.1, -0.3, 0.4, 0.0, 0.8, 0.2])
T_base_tcp = jg.fk(chain, q)
print("TCP position [m]:", np.round(np.asarray(T_base_tcp[:3, 3]), 4))

# %% [markdown]
# A sweep over a batch: any leading shape works, and everything is differentiable.

# %%
qs = chain.lower + jax.random.uniform(jax.random.key(0), (1000, 6)) * (chain.upper - chain.lower)
heights = jg.fk(chain, qs)[:, 2, 3]
print(f"TCP height over 1000 configurations: {heights.min():.3f} .. {heights.max():.3f} m")
grad_height = jax.grad(lambda q_: jg.fk(chain, q_)[2, 3])(q)
print("d height / dq:", np.round(np.asarray(grad_height), 4))
print("equals the Jacobian's z row:", np.allclose(grad_height, jg.jacobian(chain, q)[2], atol=1e-5))

# %% [markdown]
# Batched IK at 0.1 mm / 0.001 rad, and paper D's setting with joints 4 and 6 fixed.

# %%
res = jg.ik(chain, jg.fk(chain, qs), key=jax.random.key(1))
rate, iters = float(res.success.mean()), float(res.iterations.mean())
print(f"success {rate * 100:.2f}%, mean iterations {iters:.1f}")
q_d = qs.at[:, 3].set(0.0)
res_d = jg.ik(chain, jg.fk(chain, q_d), key=jax.random.key(2), fixed_joints=(3, 5), q_fixed=q_d)
print(f"paper D (q4 = 0, q6 given): success {float(res_d.success.mean()) * 100:.2f}%")
