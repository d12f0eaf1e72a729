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
