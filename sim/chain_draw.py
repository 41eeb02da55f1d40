"""The chain's output drawn block by block from its exact law, at the cost of the output rate.

Drawing the noise sample by sample at the internal rate costs ``D`` (the decimation) times the
random numbers of the output, and the filter is then evaluated at every internal sample only
for ``D - 1`` of ``D`` results to be thrown away. Both are avoidable for an FIR filter, because
the output is a LINEAR function of the internal noise, and for the Gaussian processes (WN, GM,
RW) the law of a linear function is known exactly.

Write the output as ``v_k = sum_t g_t x_{kD + t}`` (``g_t = h_{L-1-t}``, ``t = 0..L-1``), pad
``g`` to ``J D`` (``J = ceil(L / D)``) and cut it into the ``J`` polyphase rows
``A_j = g[jD : (j+1)D]``; the internal samples fall into blocks ``X_b = x[bD : (b+1)D]``, so

    v_k = sum_j U_{k+j}[j],     U_b[j] = A_j . X_b       (b = 0 .. n + J - 2).

Per process, at the internal rate (the KF table discretised at ``internal_freq``):

- WN (``sigma2``): ``X_b`` iid ``N(0, sigma2 I)``, so ``U_b`` is ``N(0, sigma2 A A^T)``.
- GM (``phi``, ``sigma2``) and RW (``phi = 1``, ``gamma2``), ``x_i = phi x_{i-1} + eta_i``: with
  ``s_b`` the last sample of block ``b`` and ``Phi[p, r] = phi^(p - r)`` (``r <= p``),
  ``X_b = phi^(p+1) s_{b-1} + Phi E_b`` and ``s_b = phi^D s_{b-1} + e_b``, ``e_b = Phi[D-1] . E_b``.
  So ``U_b[j] = (A_j Phi) . E_b + alpha_j s_{b-1}`` with ``alpha_j = sum_p A_j[p] phi^(p+1)``, and the
  states ``s_b`` form an AR(1) (a random walk) at the OUTPUT rate, run by the parallel scan.
  The GM starts stationary (``s_{-1} ~ N(0, s0)``, which gives ``x_0 ~ N(0, s0)`` as
  :meth:`GaussMarkov.simulate`); the RW starts at ``x_0 = 0`` exactly (``s_{-1} = 0`` and no
  innovation at ``i = 0``: block 0 has its own covariance), as :meth:`RandomWalk.simulate`.

Everything a block contributes is the ``(J + S)``-vector ``G_b = (sum of the projections, e_b^1,
.., e_b^S)`` (``S`` the number of GM/RW terms), Gaussian with a covariance ``Sigma`` computed once
per channel (the processes are independent, their covariances add), and independent across
blocks. It is drawn as ``G_b = C xi_b``, ``xi_b ~ N(0, I)``, ``C = diag(sd) V sqrt(Lambda)`` from the
eigendecomposition of the correlation matrix (exact for a singular ``Sigma`` too, and insensitive
to the processes' very different scales). The output then has EXACTLY the law of the sample-by-sample
path of :func:`sim.chain.apply_chain` (same mean, same covariance, Gaussian), with ``J + S``
normals per output sample instead of ``D`` per process (``J + S = 3`` against 16 for the
ADIS16405 grade's WN+GM at ``D = 8``).

QN (the difference of uniforms, not Gaussian) is drawn sample by sample at the internal rate and
filtered by the same polyphase contraction (only the kept outputs are computed); DR is
deterministic, ``v_k = mu sum_t g_t (kD + t)``. A process of another kind, an IIR filter, or a
filter so long that ``J + S`` normals cost more than ``D`` per process take the sample-by-sample path.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .imu_models import x64  # noqa: F401  (float64 before any array is made)

BLOCK_KINDS = ("WN", "GM", "RW", "QN", "DR")
"""The kinds the block path knows; any other process sends a channel to the sample-by-sample path."""
_STATEFUL = ("GM", "RW")


def polyphase(h: jax.Array, d: int) -> jax.Array:
    """``A`` (J, D): the time-reversed filter ``g_t = h_{L-1-t}`` padded to ``J D`` and cut in rows."""
    length = h.shape[0]
    j = -(-length // d)
    g = jnp.zeros(j * d, h.dtype).at[:length].set(h[::-1])
    return g.reshape(j, d)


def usable(model, chain, d: int) -> bool:
    """Whether the block path applies: an FIR filter, known kinds, and fewer normals per output."""
    if model is None or not chain.is_fir:
        return False
    kinds = [c.kind for c in model.components]
    if any(k not in BLOCK_KINDS for k in kinds):
        return False
    j = -(-chain.length() // d)
    n_gauss = sum(k in ("WN", "GM", "RW") for k in kinds)
    n_state = sum(k in _STATEFUL for k in kinds)
    return n_gauss == 0 or j + n_state < d * n_gauss


def polyphase_filter(x: jax.Array, a: jax.Array, n: int) -> jax.Array:
    """The ``n`` kept outputs of the FIR (polyphase rows ``a``) over the internal samples ``x``
    (at least ``(n + J - 1) D`` of them): ``U = X A^T`` on the blocks, ``v_k = sum_j U_{k+j}[j]``.
    Only the kept outputs are computed (``J D`` products each, against ``D L`` for a full convolution)."""
    jn, d = a.shape
    nb = n + jn - 1
    u = x[: nb * d].reshape(nb, d) @ a.T
    return sum(u[j : j + n, j] for j in range(jn))


def block_covariance(model, a: jax.Array):
    """``(Sigma, Sigma_0, alpha, phi_d)`` of the block vector ``G_b`` (see the module docstring):
    ``Sigma_0`` for block 0 (the RW has no innovation at ``i = 0``), ``alpha`` (S, J) the weights of
    the previous states, ``phi_d`` (S,) the states' coefficient ``phi^D`` at the output rate."""
    jn, d = a.shape
    states = [c for c in model.components if c.kind in _STATEFUL]
    size = jn + len(states)
    sigma = jnp.zeros((size, size))
    sigma0 = jnp.zeros((size, size))
    alpha, phi_d = [], []
    p = jnp.arange(d, dtype=jnp.float64)
    s = 0
    for comp in model.components:
        if comp.kind == "WN":
            blk = comp.sigma2 * (a @ a.T)
            sigma = sigma.at[:jn, :jn].add(blk)
            sigma0 = sigma0.at[:jn, :jn].add(blk)
        elif comp.kind in _STATEFUL:
            # powers of phi through beta dt (phi rounds to 1 for slow GMs); RW: phi = 1, beta dt = 0
            bdt = comp.beta_dt if comp.kind == "GM" else jnp.zeros(())
            var = comp.sigma2 if comp.kind == "GM" else comp.gamma2
            lag = p[:, None] - p[None, :]
            big_phi = jnp.where(lag >= 0, jnp.exp(-bdt * jnp.maximum(lag, 0.0)), 0.0)
            m = jnp.concatenate([a @ big_phi, big_phi[d - 1][None, :]])  # (J + 1, D)
            rows = jnp.concatenate([jnp.arange(jn), jnp.asarray([jn + s])])
            full = var * (m @ m.T)
            sigma = sigma.at[rows[:, None], rows[None, :]].add(full)
            if comp.kind == "RW":
                first = var * jnp.outer(m[:, 0], m[:, 0])
                sigma0 = sigma0.at[rows[:, None], rows[None, :]].add(full - first)
            else:
                sigma0 = sigma0.at[rows[:, None], rows[None, :]].add(full)
            alpha.append(a @ jnp.exp(-bdt * (p + 1.0)))
            phi_d.append(jnp.exp(-bdt * d))
            s += 1
    alpha = jnp.stack(alpha) if alpha else jnp.zeros((0, jn))
    phi_d = jnp.stack(phi_d) if phi_d else jnp.zeros((0,))
    return sigma, sigma0, alpha, phi_d


def _root(sigma: jax.Array) -> jax.Array:
    """``C`` with ``C C^T = Sigma``: the symmetric root of the correlation matrix, rescaled."""
    sd = jnp.sqrt(jnp.clip(jnp.diagonal(sigma), 0.0))
    inv = jnp.where(sd > 0, 1.0 / jnp.where(sd > 0, sd, 1.0), 0.0)
    corr = sigma * inv[:, None] * inv[None, :]
    lam, vec = jnp.linalg.eigh(corr)
    return sd[:, None] * (vec * jnp.sqrt(jnp.clip(lam, 0.0))[None, :])


def _ar1_states(phi_d, e, start):
    """``s_b = phi_d s_{b-1} + e_b`` from ``s_{-1} = start``, by a sequential ``lax.scan`` at the
    output rate (on CPU it runs faster than the associative scan and compiles in a fraction of its time)."""

    def step(s, eb):
        s = phi_d * s + eb
        return s, s

    return jax.lax.scan(step, start, e)[1]


def gaussian_blocks(model, a: jax.Array, n: int, xi: jax.Array, z0: jax.Array) -> jax.Array:
    """The WN/GM/RW part of ``v`` (``n`` outputs) from the standard normals ``xi`` (J + S, at least
    n + J - 1) and ``z0`` (S,) (the GM starts): linear in them, so its covariance can be checked
    exactly. ``xi`` is laid out one row per coordinate, each row drawn on its own (on CPU an
    ``(n, 3)`` draw costs about three times three ``(n,)`` draws)."""
    jn = a.shape[0]
    sigma, sigma0, alpha, phi_d = block_covariance(model, a)
    g = _root(sigma) @ xi  # G_b = C xi_b for every block: one small matrix product
    g = g.at[:, 0].set(_root(sigma0) @ xi[:, 0])
    u = g[:jn]
    states = [c for c in model.components if c.kind in _STATEFUL]
    for s, comp in enumerate(states):
        start = jnp.sqrt(comp.stationary_variance) * z0[s] if comp.kind == "GM" else jnp.zeros(())
        st = _ar1_states(phi_d[s], g[jn + s], start)
        prev = jnp.concatenate([start[None], st[:-1]])
        u = u + alpha[s][:, None] * prev[None, :]
    return sum(u[j, j : j + n] for j in range(jn))


def n_normals(model, a: jax.Array) -> tuple[int, int]:
    """``(J + S, S)``: the normals per block and the GM/RW starts."""
    s = sum(c.kind in _STATEFUL for c in model.components)
    return a.shape[0] + s, s


def block_noise(model, h: jax.Array, d: int, n: int, key) -> jax.Array:
    """The filtered, decimated noise ``v_k`` (``n`` outputs) of ``model`` (its processes at the
    internal rate) through the FIR ``h`` decimated by ``d``, drawn block by block (module docstring)."""
    a = polyphase(h, d)
    jn = a.shape[0]
    nb = n + jn - 1
    k_gauss, k_start, k_qn = jax.random.split(key, 3)
    kinds = [c.kind for c in model.components]
    v = jnp.zeros(n)
    if any(k in ("WN", "GM", "RW") for k in kinds):
        width, s = n_normals(model, a)
        # an even count of blocks (the last one unused when nb is odd): threefry makes its numbers
        # in pairs, and an odd length costs about 3x on CPU
        xi = jnp.stack([jax.random.normal(k, (nb + nb % 2,)) for k in jax.random.split(k_gauss, width)])
        z0 = jax.random.normal(k_start, (s,))
        v = v + gaussian_blocks(model, a, n, xi, z0)
    for comp in model.components:
        if comp.kind == "QN":
            v = v + polyphase_filter(comp.simulate(k_qn, nb * d), a, n)
        elif comp.kind == "DR":
            t = jnp.arange(d * jn, dtype=jnp.float64)
            k = jnp.arange(n, dtype=jnp.float64)
            v = v + comp.mu * (k * d * jnp.sum(a) + jnp.sum(a.reshape(-1) * t))
    return v
