"""The profiler's parsing (bench/op_profile.py): op classes, HLO labels and trace sums on a tiny program."""

import jax
import jax.numpy as jnp
import pytest

from bench.op_profile import hlo_op_labels, op_class, trace_ops


def _mlp_grad():
    def loss(w, x):
        return jnp.sum(jnp.tanh(x @ w) ** 2)
    return jax.jit(jax.grad(loss))


def test_op_class():
    assert op_class('ynn_fusion.73') == 'matmul'
    assert op_class('dot.287') == 'matmul'
    assert op_class('gather_fusion.2') == 'gather/slice'
    assert op_class('dynamic-slice.4') == 'gather/slice'
    assert op_class('multiply_add_fusion') == 'other'


def test_hlo_labels_name_forward_and_backward_dots():
    w, x = jnp.ones((64, 64)) * 0.01, jnp.ones((32, 64))
    text = _mlp_grad().lower(w, x).compile().as_text()
    labels = hlo_op_labels(text)
    dots = {k: v for k, v in labels.items() if op_class(k) == 'matmul'}
    assert dots, labels
    assert any(' bwd ' in v for v in dots.values())  # the gradient's dots come from the transpose
    assert all(v.startswith('f32[') for v in dots.values())


def test_trace_sums_matmul_time():
    w, x = jnp.ones((256, 256)) * 0.01, jnp.ones((256, 256))
    f = _mlp_grad()
    f(w, x).block_until_ready()
    per_class, span, per_op = trace_ops(lambda: [f(w, x) for _ in range(3)][-1])
    assert per_class['matmul'] > 0 and span > 0
    assert sum(per_class.values()) == pytest.approx(sum(per_op.values()))
