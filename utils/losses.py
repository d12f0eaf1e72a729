"""Small pure loss helpers shared by agents, each pinned by a hand-computed test (tests/test_losses.py).

Shapes: every argument is an array of the same shape (usually ``(B,)``); results are scalars
unless stated. Suffix ``_t`` / ``_tp1`` marks the time index where it matters.
"""

import jax
import jax.numpy as jnp

AWR_MAX_WEIGHT = 100.0


def expectile_weight(adv, expectile):
    """|tau - 1(adv < 0)|: tau where the advantage is non-negative, 1 - tau where it is negative."""
    return jnp.where(adv >= 0, expectile, 1 - expectile)


def expectile_loss(adv, diff, expectile):
    """mean_b[ w_tau(adv) * diff^2 ]; the weight's sign comes from ``adv`` (GCIVL/HIQL use a target-net advantage)."""
    return jnp.mean(expectile_weight(adv, expectile) * diff**2)


def awr_weights(adv, alpha, max_weight=AWR_MAX_WEIGHT):
    """exp(alpha * adv), capped at 100 (OGBench's AWR weights)."""
    return jnp.minimum(jnp.exp(alpha * adv), max_weight)


def iql_value_loss(rewards, masks, discount, next_v1_t, next_v2_t, v1_t, v2_t, v1, v2, expectile):
    """GCIVL/HIQL's action-free IQL value loss for a 2-member ensemble (OGBench ``value_loss``).

    ``*_t``-free names are online values (with gradient); ``*_t`` suffixed ones are target-network
    values. The expectile weight uses the min target bootstrap against the mean target baseline;
    each online member regresses its own target. Returns (loss, adv, q) for logging.
    """
    next_v_t = jnp.minimum(next_v1_t, next_v2_t)
    q = rewards + discount * masks * next_v_t
    adv = q - (v1_t + v2_t) / 2
    q1 = rewards + discount * masks * next_v1_t
    q2 = rewards + discount * masks * next_v2_t
    loss = expectile_loss(adv, q1 - v1, expectile) + expectile_loss(adv, q2 - v2, expectile)
    return loss, adv, q


def ddpgbc_actor_loss(q, log_prob, alpha):
    """-mean(q) / sg(mean|q|) - alpha * mean(log pi(a|s,g)): DDPG+BC with OGBench's Q normalisation."""
    q_loss = -q.mean() / jax.lax.stop_gradient(jnp.abs(q).mean() + 1e-6)
    bc_loss = -(alpha * log_prob).mean()
    return q_loss + bc_loss, q_loss, bc_loss


# --- QRL: quasimetrics and the constrained value objective -----------------------------------


def interval_union_length(starts, ends):
    """Lebesgue length of the union of the intervals [starts_j, max(starts_j, ends_j)] along the last axis.

    Shapes: ``(..., n)`` -> ``(...)``. An interval with ``end <= start`` is empty. Method: order the
    intervals by start (ties by index); interval j then adds ``max(0, end_j - max(start_j, reach_j))``,
    where ``reach_j`` is the furthest end among the intervals ordered before it (each of them starts at
    or before ``start_j``, so the part of their union right of ``start_j`` is ``[start_j, reach_j]``).
    ``reach_j`` is a masked max over an ``(n, n)`` "i comes before j" table instead of a sort and a
    cumulative max: the same selected values and gradients, 2-4x faster on CPU for IQE's n = 8
    (``bench/iqe_bench.py``), where sorting and its gather/scatter took half of QRL's update. The
    order carries no gradient.
    """
    ends = jnp.maximum(ends, starts)  # empty intervals become zero-length intervals at their start
    s = jax.lax.stop_gradient(starts)
    s_i, s_j = s[..., :, None], s[..., None, :]  # axis -2: the candidate predecessor i, axis -1: j
    index = jnp.arange(starts.shape[-1])
    before = (s_i < s_j) | ((s_i == s_j) & (index[:, None] < index[None, :]))
    reach = jnp.max(jnp.where(before, ends[..., :, None], -jnp.inf), axis=-2)  # -inf: nothing before j
    return jnp.sum(jnp.maximum(ends - jnp.maximum(starts, reach), 0.0), axis=-1)


def interval_union_length_sorted(starts, ends):
    """``interval_union_length`` by sorting and a cumulative max: the textbook method, kept as the
    reference that tests and ``bench/iqe_bench.py`` compare the masked-max version against."""
    ends = jnp.maximum(ends, starts)
    order = jnp.argsort(starts, axis=-1)
    s, e = jnp.take_along_axis(starts, order, axis=-1), jnp.take_along_axis(ends, order, axis=-1)
    reach = jax.lax.cummax(e, axis=e.ndim - 1)
    prev_reach = jnp.concatenate([s[..., :1], reach[..., :-1]], axis=-1)  # nothing precedes the first interval
    return jnp.sum(jnp.maximum(e - jnp.maximum(s, prev_reach), 0.0), axis=-1)


def iqe_components(x, y, dim_per_component):
    """IQE components of latents ``x`` (from s) and ``y`` (from g): ``(..., D), (..., D) -> (..., D // k)``.

    The latent is cut into groups of ``k = dim_per_component`` coordinates; component c is the total
    length of the union over the group's coordinates j of [x_j, y_j] (empty where x_j >= y_j).
    """
    if x.shape[-1] % dim_per_component:
        raise ValueError(f'IQE latent dim {x.shape[-1]} is not a multiple of dim_per_component={dim_per_component}.')
    shape = (*x.shape[:-1], x.shape[-1] // dim_per_component, dim_per_component)
    return interval_union_length(x.reshape(shape), y.reshape(shape))


def iqe_distance(x, y, dim_per_component, mix):
    """IQE quasimetric d(x, y) = mix * mean_c(component_c) + (1 - mix) * max_c(component_c); ``mix`` in [0, 1]."""
    components = iqe_components(x, y, dim_per_component)
    return mix * components.mean(axis=-1) + (1 - mix) * components.max(axis=-1)


def mrn_distance(x, y):
    """MRN quasimetric: first half of the latent symmetric, second half asymmetric.

    d = sqrt(max(|x_sym - y_sym|^2, 1e-12)) + max_j relu(x_asym - y_asym)_j. Shapes ``(..., D) -> (...)``.
    """
    half = x.shape[-1] // 2
    d_sym = jnp.sqrt(jnp.maximum(jnp.sum((x[..., :half] - y[..., :half]) ** 2, axis=-1), 1e-12))
    d_asym = jnp.max(jax.nn.relu(x[..., half:] - y[..., half:]), axis=-1)
    return d_sym + d_asym


def qrl_value_and_dual_losses(d_neg, d_pos, lam, eps):
    """QRL's constrained objective as OGBench trains it (one Adam over both terms).

    * push random pairs apart with a saturating reward: ``neg = mean 100 * softplus(5 - d_neg / 100)``;
    * constraint on transitions d(s, s') <= 1: ``pos = mean relu(d_pos - 1)^2``;
    * value loss ``neg + sg(lam) * pos``; dual loss ``lam * (eps - sg(pos))`` (lam grows while pos > eps).

    ``d_neg``, ``d_pos``: ``(B,)``; ``lam``: a positive scalar. Returns (value_loss, dual_loss, neg, pos).
    """
    neg = jnp.mean(100.0 * jax.nn.softplus(5.0 - d_neg / 100.0))
    pos = jnp.mean(jax.nn.relu(d_pos - 1.0) ** 2)
    value_loss = neg + jax.lax.stop_gradient(lam) * pos
    dual_loss = lam * (eps - jax.lax.stop_gradient(pos))
    return value_loss, dual_loss, neg, pos


# --- CRL: contrastive critic ---------------------------------------------------------------------


def contrastive_logits(phi, psi):
    """All-pairs logits ``L[i, j] = <phi_i, psi_j> / sqrt(D)``: ``(..., B, D), (..., B, D) -> (..., B, B)``.

    Leading axes (e.g. the ensemble axis) are kept; row i's positive is column i.
    """
    return jnp.einsum('...ik,...jk->...ij', phi, psi) / jnp.sqrt(phi.shape[-1])


def binary_cross_entropy_with_logits(logits, labels):
    """Elementwise -[y log sigmoid(l) + (1 - y) log sigmoid(-l)], computed stably with log_sigmoid."""
    return -(labels * jax.nn.log_sigmoid(logits) + (1.0 - labels) * jax.nn.log_sigmoid(-logits))


def contrastive_bce_loss(logits):
    """CRL's loss: BCE with label 1 on the diagonal and 0 elsewhere, averaged over all entries (and leading axes)."""
    labels = jnp.eye(logits.shape[-1], dtype=logits.dtype)
    return jnp.mean(binary_cross_entropy_with_logits(logits, labels))
