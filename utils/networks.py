"""Network building blocks shared by the agents (OGBench's architectures, our code).

Conventions (OGBench ``impls/utils/networks.py``):

* MLP hidden layer = Dense -> GELU (tanh approximation) -> LayerNorm (if enabled): the norm comes
  *after* the activation. Kernels use Glorot-uniform init, biases zero.
* Ensembles are ``num`` independently initialised copies with parameters stacked on axis 0;
  their outputs are stacked on axis 0.
* Actors have no LayerNorm, a mean head initialised with scale 0.01, and (for every GCRL agent) a
  constant standard deviation of 1; there is no tanh squashing unless asked for (SAC).
"""

from typing import Any, Optional, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


def default_init(scale=1.0):
    return nn.initializers.variance_scaling(scale, 'fan_avg', 'uniform')


def ensemblize(cls, num_qs, out_axes=0):
    """Turn a module class into an ensemble of ``num_qs`` independently initialised copies."""
    return nn.vmap(
        cls,
        variable_axes={'params': 0},
        split_rngs={'params': True},
        in_axes=None,
        out_axes=out_axes,
        axis_size=num_qs,
    )


def length_normalize(x, target_norm):
    """Scale ``x`` along its last axis to norm ``target_norm`` (HIQL: sqrt(rep_dim)); no epsilon, as OGBench."""
    return x / jnp.linalg.norm(x, axis=-1, keepdims=True) * target_norm


class MLP(nn.Module):
    hidden_dims: Sequence[int]
    activations: Any = nn.gelu
    activate_final: bool = False
    kernel_init: Any = default_init()
    layer_norm: bool = False

    @nn.compact
    def __call__(self, x):
        for i, size in enumerate(self.hidden_dims):
            x = nn.Dense(size, kernel_init=self.kernel_init)(x)
            if i + 1 < len(self.hidden_dims) or self.activate_final:
                x = self.activations(x)
                if self.layer_norm:
                    x = nn.LayerNorm()(x)
        return x


class ResidualMLP(nn.Module):
    """SimBa's network (Lee et al., 2025, arXiv:2410.09754): a Dense embedding to ``width``, then
    ``num_blocks`` pre-LayerNorm residual blocks x + W2 relu(W1 LN(x)) with a 4x inner width, then a
    final LayerNorm; with ``out_dim`` an output Dense on top. The residual path keeps a linear route
    from input to output, and the norms keep deep critics trainable at one update per step."""

    width: int
    num_blocks: int
    out_dim: Optional[int] = None

    @nn.compact
    def __call__(self, x):
        x = nn.Dense(self.width, kernel_init=nn.initializers.orthogonal(1.0))(x)
        for _ in range(self.num_blocks):
            h = nn.relu(nn.Dense(4 * self.width, kernel_init=nn.initializers.he_normal())(nn.LayerNorm()(x)))
            x = x + nn.Dense(self.width, kernel_init=nn.initializers.he_normal())(h)
        x = nn.LayerNorm()(x)
        if self.out_dim is not None:
            x = nn.Dense(self.out_dim, kernel_init=default_init())(x)
        return x


class ObsNorm(nn.Module):
    """(x - mean) / std with ``mean`` and ``std`` stored as parameters behind a stop-gradient: their
    gradients are zero, so Adam never moves them and only :meth:`SACAgent.with_obs_stats` sets them."""

    @nn.compact
    def __call__(self, x):
        mean = self.param('mean', nn.initializers.zeros, (x.shape[-1],))
        std = self.param('std', nn.initializers.ones, (x.shape[-1],))
        return (x - jax.lax.stop_gradient(mean)) / jax.lax.stop_gradient(std)


class LengthNormalize(nn.Module):
    """Project onto the sphere of radius sqrt(dim) (HIQL's goal representation)."""

    @nn.compact
    def __call__(self, x):
        return length_normalize(x, jnp.sqrt(x.shape[-1]))


class Identity(nn.Module):
    @nn.compact
    def __call__(self, x):
        return x


# --- distributions ---------------------------------------------------------------------------


class DiagGaussian:
    """Diagonal Gaussian, optionally tanh-squashed. Only what the agents use: sample, log_prob, mode."""

    def __init__(self, loc, scale, tanh_squash=False):
        self.loc = loc
        self.scale = scale
        self.tanh_squash = tanh_squash

    def _base_log_prob(self, x):
        z = (x - self.loc) / self.scale
        return jnp.sum(-0.5 * z**2 - jnp.log(self.scale) - 0.5 * jnp.log(2 * jnp.pi), axis=-1)

    def log_prob(self, x):
        if not self.tanh_squash:
            return self._base_log_prob(x)
        x = jnp.clip(x, -1 + 1e-6, 1 - 1e-6)
        pre = jnp.arctanh(x)
        return self._base_log_prob(pre) - jnp.sum(jnp.log(1 - x**2 + 1e-6), axis=-1)

    def sample(self, seed):
        return self.sample_and_log_prob(seed)[0]

    def sample_and_log_prob(self, seed):
        pre = self.loc + self.scale * jax.random.normal(seed, self.loc.shape)
        log_prob = self._base_log_prob(pre)
        if not self.tanh_squash:
            return pre, log_prob
        # Change of variables for a = tanh(u), written in the numerically stable softplus form.
        log_det = jnp.sum(2 * (jnp.log(2.0) - pre - jax.nn.softplus(-2 * pre)), axis=-1)
        return jnp.tanh(pre), log_prob - log_det

    def mode(self):
        return jnp.tanh(self.loc) if self.tanh_squash else self.loc

    def entropy_proxy(self):
        return jnp.sum(jnp.log(self.scale), axis=-1)


# --- goal-conditioned heads -----------------------------------------------------------------


class GCActor(nn.Module):
    """Gaussian policy pi(a | s, g) on ``[s; g]`` (or on an encoder's output)."""

    hidden_dims: Sequence[int]
    action_dim: int
    log_std_min: Optional[float] = -5
    log_std_max: Optional[float] = 2
    tanh_squash: bool = False
    state_dependent_std: bool = False
    const_std: bool = True
    final_fc_init_scale: float = 1e-2
    layer_norm: bool = False
    gc_encoder: nn.Module = None
    residual_blocks: int = 0  # > 0: a ResidualMLP of width hidden_dims[0] instead of the MLP (SimBa)

    def setup(self):
        if self.residual_blocks:
            self.actor_net = ResidualMLP(self.hidden_dims[0], self.residual_blocks)
        else:
            self.actor_net = MLP(self.hidden_dims, activate_final=True, layer_norm=self.layer_norm)
        self.mean_net = nn.Dense(self.action_dim, kernel_init=default_init(self.final_fc_init_scale))
        if self.state_dependent_std:
            self.log_std_net = nn.Dense(self.action_dim, kernel_init=default_init(self.final_fc_init_scale))
        elif not self.const_std:
            self.log_stds = self.param('log_stds', nn.initializers.zeros, (self.action_dim,))

    def __call__(self, observations, goals=None, goal_encoded=False, temperature=1.0):
        if self.gc_encoder is not None:
            inputs = self.gc_encoder(observations, goals, goal_encoded=goal_encoded)
        else:
            inputs = observations if goals is None else jnp.concatenate([observations, goals], axis=-1)
        outputs = self.actor_net(inputs)
        means = self.mean_net(outputs)
        if self.state_dependent_std:
            log_stds = self.log_std_net(outputs)
        elif self.const_std:
            log_stds = jnp.zeros_like(means)
        else:
            log_stds = self.log_stds
        log_stds = jnp.clip(log_stds, self.log_std_min, self.log_std_max)
        # Temperature 0 gives a point mass: sampling returns the mean exactly (OGBench's evaluation).
        scale = jnp.broadcast_to(jnp.exp(log_stds) * temperature, means.shape)
        return DiagGaussian(means, scale, tanh_squash=self.tanh_squash)


class GCValue(nn.Module):
    """V(s, g) or Q(s, g, a) on ``[s; g; a]``, optionally a 2-member ensemble (outputs on axis 0)."""

    hidden_dims: Sequence[int]
    layer_norm: bool = True
    ensemble: bool = True
    gc_encoder: nn.Module = None
    residual_blocks: int = 0  # > 0: a ResidualMLP of width hidden_dims[0] instead of the MLP (SimBa)

    def setup(self):
        if self.residual_blocks:
            net, kwargs = ResidualMLP, dict(width=self.hidden_dims[0], num_blocks=self.residual_blocks, out_dim=1)
        else:
            net, kwargs = MLP, dict(hidden_dims=(*self.hidden_dims, 1), activate_final=False,
                                    layer_norm=self.layer_norm)
        self.value_net = (ensemblize(net, 2) if self.ensemble else net)(**kwargs)

    def __call__(self, observations, goals=None, actions=None):
        if self.gc_encoder is not None:
            inputs = [self.gc_encoder(observations, goals)]
        else:
            inputs = [observations] if goals is None else [observations, goals]
        if actions is not None:
            inputs.append(actions)
        return self.value_net(jnp.concatenate(inputs, axis=-1)).squeeze(-1)


class GCBilinearValue(nn.Module):
    """Contrastive critic <phi(s[, a]), psi(g)> / sqrt(latent_dim) (CRL); ensemble of 2 by default."""

    hidden_dims: Sequence[int]
    latent_dim: int
    layer_norm: bool = True
    ensemble: bool = True
    value_exp: bool = False

    def setup(self):
        mlp_class = ensemblize(MLP, 2) if self.ensemble else MLP
        self.phi = mlp_class((*self.hidden_dims, self.latent_dim), activate_final=False, layer_norm=self.layer_norm)
        self.psi = mlp_class((*self.hidden_dims, self.latent_dim), activate_final=False, layer_norm=self.layer_norm)

    def __call__(self, observations, goals, actions=None, info=False):
        phi_inputs = observations if actions is None else jnp.concatenate([observations, actions], axis=-1)
        phi = self.phi(phi_inputs)
        psi = self.psi(goals)
        v = (phi * psi).sum(axis=-1) / jnp.sqrt(self.latent_dim)
        if self.value_exp:
            v = jnp.exp(v)
        if info:
            return v, phi, psi
        return v


class GCEncoder(nn.Module):
    """Goal-conditioned encoder: ``[state_encoder(s); goal_encoder(s, g)]``.

    HIQL uses it with ``state_encoder=None`` and a concatenated-input ``concat_encoder`` that maps
    ``[s; g]`` to the length-normalised representation phi(s, g); with ``goal_encoded=True`` the
    goal argument already is a representation and passes through unchanged (acting time).
    """

    state_encoder: nn.Module = None
    goal_encoder: nn.Module = None
    concat_encoder: nn.Module = None

    @nn.compact
    def __call__(self, observations, goals=None, goal_encoded=False):
        reps = []
        if self.state_encoder is not None:
            reps.append(self.state_encoder(observations))
        else:
            reps.append(observations)
        if goals is not None:
            if goal_encoded:
                reps.append(goals)
            else:
                if self.goal_encoder is not None:
                    reps.append(self.goal_encoder(goals))
                if self.concat_encoder is not None:
                    reps.append(self.concat_encoder(jnp.concatenate([observations, goals], axis=-1)))
        return jnp.concatenate(reps, axis=-1)


# --- quasimetric values and latent dynamics (QRL) -----------------------------------------------

from utils.losses import iqe_distance, mrn_distance  # noqa: E402  (the pure quasimetric math lives in losses.py)


class GCIQEValue(nn.Module):
    """IQE quasimetric d(s, g) on a shared encoder phi (QRL's default value; V = -d).

    ``phi`` is an MLP to ``latent_dim`` (LayerNorm per config); the mean/max mixing weight is
    ``sigmoid(alpha)`` with a learned scalar ``alpha`` initialised at 0 (weight 0.5). With
    ``is_phi=True`` the two inputs already are latents; with ``info=True`` it also returns them.
    """

    hidden_dims: Sequence[int]
    latent_dim: int
    dim_per_component: int = 8
    layer_norm: bool = True

    def setup(self):
        self.phi = MLP((*self.hidden_dims, self.latent_dim), activate_final=False, layer_norm=self.layer_norm)
        self.alpha = self.param('alpha', nn.initializers.zeros, ())

    def __call__(self, observations, goals, is_phi=False, info=False):
        phi_s, phi_g = (observations, goals) if is_phi else (self.phi(observations), self.phi(goals))
        d = iqe_distance(phi_s, phi_g, self.dim_per_component, jax.nn.sigmoid(self.alpha))
        return (d, phi_s, phi_g) if info else d


class GCMRNValue(nn.Module):
    """MRN quasimetric d(s, g) on a shared encoder phi (QRL's alternative value); same interface as GCIQEValue."""

    hidden_dims: Sequence[int]
    latent_dim: int
    layer_norm: bool = True

    def setup(self):
        self.phi = MLP((*self.hidden_dims, self.latent_dim), activate_final=False, layer_norm=self.layer_norm)

    def __call__(self, observations, goals, is_phi=False, info=False):
        phi_s, phi_g = (observations, goals) if is_phi else (self.phi(observations), self.phi(goals))
        d = mrn_distance(phi_s, phi_g)
        return (d, phi_s, phi_g) if info else d


class LatentDynamics(nn.Module):
    """Residual latent model z' = z + f([z; a]) (QRL's ddpgbc actor plans through it)."""

    hidden_dims: Sequence[int]
    latent_dim: int
    layer_norm: bool = True

    @nn.compact
    def __call__(self, latents, actions):
        f = MLP((*self.hidden_dims, self.latent_dim), activate_final=False, layer_norm=self.layer_norm)
        return latents + f(jnp.concatenate([latents, actions], axis=-1))


class LogParam(nn.Module):
    """A positive scalar stored as its log (init ``log(init_value)``); calling it returns the scalar."""

    init_value: float = 1.0

    @nn.compact
    def __call__(self):
        log_value = self.param('log_value', nn.initializers.constant(jnp.log(self.init_value)), ())
        return jnp.exp(log_value)
