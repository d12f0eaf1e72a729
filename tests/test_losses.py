"""Hand-computed checks of the pure loss helpers (rlax style), with and without jit."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from utils.losses import awr_weights, ddpgbc_actor_loss, expectile_loss, iql_value_loss
from utils.networks import DiagGaussian, length_normalize

JIT = [lambda f: f, jax.jit]


@pytest.mark.parametrize('wrap', JIT)
def test_expectile_loss_by_hand(wrap):
    adv = jnp.array([1.0, -2.0, 0.0])
    diff = jnp.array([2.0, 1.0, 3.0])
    # weights 0.7, 0.3, 0.7 (adv = 0 counts as non-negative): (0.7*4 + 0.3*1 + 0.7*9) / 3
    assert float(wrap(expectile_loss)(adv, diff, 0.7)) == pytest.approx((2.8 + 0.3 + 6.3) / 3, rel=1e-6)


@pytest.mark.parametrize('wrap', JIT)
def test_length_normalisation_by_hand(wrap):
    x = jnp.array([[3.0, 4.0], [0.0, -2.0]])
    out = wrap(lambda v: length_normalize(v, jnp.sqrt(2.0)))(x)
    np.testing.assert_allclose(out, [[0.6 * 2**0.5, 0.8 * 2**0.5], [0.0, -(2**0.5)]], rtol=1e-6)
    np.testing.assert_allclose(jnp.linalg.norm(out, axis=-1), [2**0.5] * 2, rtol=1e-6)


@pytest.mark.parametrize('wrap', JIT)
def test_awr_weights_capped_at_100(wrap):
    w = wrap(awr_weights)(jnp.array([0.0, 1.0, 10.0]), 3.0)
    np.testing.assert_allclose(w, [1.0, np.exp(3.0), 100.0], rtol=1e-6)


@pytest.mark.parametrize('wrap', JIT)
def test_iql_value_loss_by_hand(wrap):
    r, m, gamma = jnp.array([-1.0, 0.0]), jnp.array([1.0, 0.0]), 0.5
    next_v1_t, next_v2_t = jnp.array([-2.0, -4.0]), jnp.array([-3.0, -1.0])
    v1_t, v2_t = jnp.array([-1.0, 0.0]), jnp.array([-3.0, 0.0])
    v1, v2 = jnp.array([-2.0, 1.0]), jnp.array([-2.5, 0.5])
    loss, adv, q = wrap(iql_value_loss)(r, m, gamma, next_v1_t, next_v2_t, v1_t, v2_t, v1, v2, 0.7)
    # q = r + gamma*m*min(next) = [-1 + 0.5*-3, 0] = [-2.5, 0]; baseline mean(v_t) = [-2, 0]; adv = [-0.5, 0]
    np.testing.assert_allclose(q, [-2.5, 0.0])
    np.testing.assert_allclose(adv, [-0.5, 0.0])
    # q1 = [-1 + 0.5*-2, 0] = [-2, 0]; q2 = [-1 + 0.5*-3, 0] = [-2.5, 0]; weights [0.3, 0.7]
    l1 = (0.3 * (-2 - -2.0) ** 2 + 0.7 * (0 - 1.0) ** 2) / 2
    l2 = (0.3 * (-2.5 - -2.5) ** 2 + 0.7 * (0 - 0.5) ** 2) / 2
    assert float(loss) == pytest.approx(l1 + l2, rel=1e-6)


@pytest.mark.parametrize('wrap', JIT)
def test_iql_value_loss_weighs_both_sides_of_the_expectile(wrap):
    """One sample above its target baseline (weight tau = 0.9) and one below (weight 0.1), both with an error of
    another size, so swapping the two weights changes the loss."""
    r, m, gamma = jnp.array([0.0, 0.0]), jnp.array([1.0, 1.0]), 1.0
    next_v1_t = next_v2_t = jnp.array([1.0, -1.0])
    v1_t = v2_t = jnp.array([0.0, 0.0])  # adv = q - 0 = [1, -1]
    v1, v2 = jnp.array([0.0, 0.0]), jnp.array([3.0, -2.0])  # errors q - v: [1, -1] and [-2, 1]
    loss, adv, _ = wrap(iql_value_loss)(r, m, gamma, next_v1_t, next_v2_t, v1_t, v2_t, v1, v2, 0.9)
    np.testing.assert_allclose(adv, [1.0, -1.0])
    l1 = (0.9 * 1.0 + 0.1 * 1.0) / 2
    l2 = (0.9 * 4.0 + 0.1 * 1.0) / 2
    assert float(loss) == pytest.approx(l1 + l2, rel=1e-6)
    flipped, _, _ = wrap(iql_value_loss)(r, m, gamma, next_v1_t, next_v2_t, v1_t, v2_t, v1 * 0, v2 * 0 + 1.0, 0.9)
    # v2 = 1 everywhere: errors [0, -2]; the 0.1 weight alone carries the second member's loss
    assert float(flipped) == pytest.approx((0.9 * 1 + 0.1 * 1) / 2 + (0.9 * 0 + 0.1 * 4) / 2, rel=1e-6)


def test_target_update_moves_a_different_target_by_tau():
    """Polyak averaging with a target that differs from the online network: tau * online + (1 - tau) * target."""
    from utils.flax_utils import target_update

    class Net:
        params = {'modules_value': {'w': jnp.array([1.0, 2.0])}, 'modules_target_value': {'w': jnp.array([5.0, -2.0])}}
    new = target_update(Net, 'value', 0.25)
    np.testing.assert_allclose(new['modules_target_value']['w'], [0.25 * 1 + 0.75 * 5, 0.25 * 2 + 0.75 * -2])


@pytest.mark.parametrize('wrap', JIT)
def test_ddpgbc_actor_loss_by_hand(wrap):
    q = jnp.array([-1.0, -3.0])
    log_prob = jnp.array([-2.0, -4.0])
    total, q_loss, bc_loss = wrap(ddpgbc_actor_loss)(q, log_prob, 0.5)
    assert float(q_loss) == pytest.approx(2.0 / 2.0, rel=1e-5)  # -mean(q) / mean|q| = 2 / 2
    assert float(bc_loss) == pytest.approx(1.5, rel=1e-6)  # -(0.5 * mean(log_prob)) = 1.5
    assert float(total) == pytest.approx(2.5, rel=1e-5)


def test_gaussian_log_prob_by_hand():
    dist = DiagGaussian(jnp.array([[0.0, 1.0]]), jnp.array([[1.0, 2.0]]))
    x = jnp.array([[1.0, 1.0]])
    expected = (-0.5 - 0.5 * np.log(2 * np.pi)) + (-np.log(2.0) - 0.5 * np.log(2 * np.pi))
    assert float(dist.log_prob(x)[0]) == pytest.approx(expected, rel=1e-6)
    np.testing.assert_allclose(dist.mode(), [[0.0, 1.0]])
    # Zero temperature: sampling returns the mean exactly.
    point = DiagGaussian(jnp.array([[0.3, -0.2]]), jnp.zeros((1, 2)))
    np.testing.assert_array_equal(point.sample(jax.random.PRNGKey(0)), np.float32([[0.3, -0.2]]))


# --- QRL and CRL: hand-computed (the survey in docs/mutation.md found these reached only through agents) ----


@pytest.mark.parametrize('union', ['interval_union_length', 'interval_union_length_sorted'])
def test_interval_union_length_by_hand(union):
    from utils import losses
    f = getattr(losses, union)
    # [0, 2] u [1, 3] u [5, 6] = [0, 3] u [5, 6]: 4; an empty interval (end < start) adds nothing.
    starts, ends = jnp.array([[1.0, 0.0, 5.0, 4.0]]), jnp.array([[3.0, 2.0, 6.0, 3.5]])
    assert float(f(starts, ends)[0]) == pytest.approx(4.0)
    # Nested [0, 5] holds [1, 2]; touching [5, 7] joins: [0, 7] = 7. Equal starts: the longer one counts once.
    starts, ends = jnp.array([[0.0, 1.0, 5.0, 0.0]]), jnp.array([[5.0, 2.0, 7.0, 3.0]])
    assert float(f(starts, ends)[0]) == pytest.approx(7.0)
    # All empty: 0.
    assert float(f(jnp.array([[2.0, 1.0]]), jnp.array([[1.0, 0.0]]))[0]) == 0.0


def test_interval_union_gradient_flows_through_the_uncovered_ends_only():
    from utils.losses import interval_union_length
    # [0, 2] u [1, 3] = [0, 3]: d/d start_0 = -1, d/d end_1 = +1, end_0 and start_1 are covered (0).
    g_starts, g_ends = jax.grad(lambda s, e: interval_union_length(s, e).sum(), argnums=(0, 1))(
        jnp.array([0.0, 1.0]), jnp.array([2.0, 3.0]))
    np.testing.assert_allclose(g_starts, [-1.0, 0.0]), np.testing.assert_allclose(g_ends, [0.0, 1.0])


def test_iqe_distance_by_hand():
    from utils.losses import iqe_components, iqe_distance
    # Two components of two coordinates: c0 = |[0, 1] u [0.5, 2]| = 2, c1 = |[3, 3.5] u [4, 3]| = 0.5.
    x, y = jnp.array([0.0, 0.5, 3.0, 4.0]), jnp.array([1.0, 2.0, 3.5, 3.0])
    np.testing.assert_allclose(iqe_components(x, y, 2), [2.0, 0.5])
    # mix 0.25: 0.25 * mean (1.25) + 0.75 * max (2) = 1.8125
    assert float(iqe_distance(x, y, 2, 0.25)) == pytest.approx(1.8125)
    assert float(iqe_distance(y, x, 2, 0.25)) != pytest.approx(1.8125)  # a quasimetric: not symmetric
    with pytest.raises(ValueError, match='multiple of dim_per_component'):
        iqe_components(x[:3], y[:3], 2)


def test_mrn_distance_by_hand():
    from utils.losses import mrn_distance
    # symmetric half: |(0, 0) - (3, 4)| = 5; asymmetric half: max relu((2, -1) - (0, 0)) = 2
    x, y = jnp.array([0.0, 0.0, 2.0, -1.0]), jnp.array([3.0, 4.0, 0.0, 0.0])
    assert float(mrn_distance(x, y)) == pytest.approx(7.0)
    assert float(mrn_distance(y, x)) == pytest.approx(5.0 + 1.0)  # relu((0, 0) - (2, -1)) = (0, 1)
    assert float(mrn_distance(x, x)) == pytest.approx(1e-6 + 0.0, abs=1e-5)  # the sqrt's floor of 1e-12


def test_qrl_losses_by_hand():
    from utils.losses import qrl_value_and_dual_losses
    d_neg, d_pos, lam, eps = jnp.array([0.0, 500.0]), jnp.array([0.5, 3.0]), jnp.array(2.0), 0.05
    value, dual, neg, pos = qrl_value_and_dual_losses(d_neg, d_pos, lam, eps)
    softplus = lambda v: np.log1p(np.exp(v))  # noqa: E731
    assert float(neg) == pytest.approx(100 * (softplus(5.0) + softplus(0.0)) / 2, rel=1e-5)
    assert float(pos) == pytest.approx((0.0 + 4.0) / 2)  # relu(0.5 - 1)^2 = 0, relu(3 - 1)^2 = 4
    assert float(value) == pytest.approx(float(neg) + 2.0 * 2.0, rel=1e-6)
    assert float(dual) == pytest.approx(2.0 * (0.05 - 2.0))
    # Gradients: lam only through the dual loss (d dual / d lam = eps - pos), pos only through the value loss.
    g_lam = jax.grad(lambda l: qrl_value_and_dual_losses(d_neg, d_pos, l, eps)[0])(lam)
    assert float(g_lam) == 0.0
    assert float(jax.grad(lambda l: qrl_value_and_dual_losses(d_neg, d_pos, l, eps)[1])(lam)) == pytest.approx(
        0.05 - 2.0)
    assert float(jax.grad(lambda d: qrl_value_and_dual_losses(d_neg, d, lam, eps)[1].sum())(d_pos).sum()) == 0.0


def test_contrastive_loss_by_hand():
    from utils.losses import binary_cross_entropy_with_logits, contrastive_bce_loss, contrastive_logits
    phi, psi = jnp.array([[1.0, 0.0], [0.0, 2.0]]), jnp.array([[2.0, 2.0], [0.0, 1.0]])
    logits = contrastive_logits(phi, psi)  # <phi_i, psi_j> / sqrt(2)
    np.testing.assert_allclose(logits, np.array([[2.0, 0.0], [4.0, 2.0]]) / np.sqrt(2), rtol=1e-6)
    np.testing.assert_allclose(contrastive_logits(phi[None], psi[None])[0], logits)  # leading axes kept
    log_sig = lambda v: -np.log1p(np.exp(-v))  # noqa: E731
    np.testing.assert_allclose(binary_cross_entropy_with_logits(jnp.array([1.0, 1.0]), jnp.array([1.0, 0.0])),
                               [-log_sig(1.0), -log_sig(-1.0)], rtol=1e-6)
    l = np.asarray(logits)
    expected = np.mean([-log_sig(l[0, 0]), -log_sig(-l[0, 1]), -log_sig(-l[1, 0]), -log_sig(l[1, 1])])
    assert float(contrastive_bce_loss(logits)) == pytest.approx(expected, rel=1e-6)


def test_the_quasimetric_and_contrastive_losses_work_row_by_row_on_batches():
    """Every QRL/CRL helper reduces over the last axis only: a batch of rows gives each row's own value."""
    from utils import losses
    rng = np.random.default_rng(0)
    x, y = jnp.asarray(rng.normal(size=(3, 8)), jnp.float32), jnp.asarray(rng.normal(size=(3, 8)), jnp.float32)
    for f in (lambda a, b: losses.interval_union_length(a, b), lambda a, b: losses.interval_union_length_sorted(a, b),
              lambda a, b: losses.iqe_distance(a, b, 4, 0.3), losses.mrn_distance):
        np.testing.assert_allclose(f(x, y), [float(f(x[i], y[i])) for i in range(3)], rtol=1e-5)
    np.testing.assert_allclose(losses.iqe_components(x, y, 4), np.stack([losses.iqe_components(x[i], y[i], 4)
                                                                         for i in range(3)]), rtol=1e-6)
    # Leading (ensemble) axes with batch 3 != latent 2: logits are (E, 3, 3), scaled by sqrt(latent dim).
    phi, psi = jnp.asarray(rng.normal(size=(2, 3, 2)), jnp.float32), jnp.asarray(rng.normal(size=(2, 3, 2)), jnp.float32)
    logits = losses.contrastive_logits(phi, psi)
    np.testing.assert_allclose(logits, np.einsum('eik,ejk->eij', phi, psi) / np.sqrt(2), rtol=1e-5)


def test_mrn_qrl_and_ddpgbc_hand_cases_that_separate_near_misses():
    from utils.losses import ddpgbc_actor_loss, mrn_distance, qrl_value_and_dual_losses
    # |(1, 1) - (4, 5)| = 5 (a sum would give |(5, 6)|); asymmetric part max relu((0, 0) - (0, 0)) = 0
    assert float(mrn_distance(jnp.array([1.0, 1.0, 0.0, 0.0]), jnp.array([4.0, 5.0, 0.0, 0.0]))) == pytest.approx(5.0)
    _, _, _, pos = qrl_value_and_dual_losses(jnp.zeros(1), jnp.array([4.0]), jnp.array(1.0), 0.05)
    assert float(pos) == pytest.approx(9.0)  # relu(4 - 1)^2, a square (not twice)
    # The 1e-6 keeps a near-zero Q finite: -mean(q) / (mean|q| + 1e-6) = -0.5 at q = 1e-6.
    q_loss = ddpgbc_actor_loss(jnp.full(2, 1e-6), jnp.zeros(2), 1.0)[1]
    assert float(q_loss) == pytest.approx(-0.5, rel=1e-3)


def test_contrastive_loss_keeps_the_logits_dtype():
    from utils.losses import contrastive_bce_loss
    logits = jnp.array([[2.0, -1.0], [0.5, 3.0]], jnp.bfloat16)
    assert contrastive_bce_loss(logits).dtype == jnp.bfloat16
