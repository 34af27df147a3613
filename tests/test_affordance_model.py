"""The OpenAD head, the baselines' heads and the losses."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from openad_gym.affordance.loss import class_weights, embedding_regression, weighted_nll
from openad_gym.affordance.model import ModelConfig, OpenADModel

torch.set_num_threads(1)


def _xyz(b=2, n=600):
    return torch.rand(b, n, 3, generator=torch.Generator().manual_seed(0)) * 2 - 1


def test_openad_head_is_scaled_cosine():
    m = OpenADModel(ModelConfig(text_dim=8)).eval()
    text = torch.randn(5, 8)
    with torch.no_grad():
        logits = m(_xyz(), text)
        assert logits.shape == (2, 5, 600)
        assert m.logit_scale.item() == pytest.approx(math.log(1 / 0.07))
        cos = logits / m.scale()
        assert cos.abs().max() <= 1 + 1e-5
        # same direction, other length: same scores (cosine)
        assert torch.allclose(m(_xyz(), 3 * text), logits, atol=1e-5)


def test_exp_temperature_option():
    m = OpenADModel(ModelConfig(text_dim=8, temperature="exp"))
    assert m.scale().item() == pytest.approx(1 / 0.07, rel=1e-5)


def test_linear_and_zslpc_heads():
    lin = OpenADModel(ModelConfig(head="linear"))
    assert lin(_xyz(1)).shape == (1, 19, 600)
    z = OpenADModel(ModelConfig(head="zslpc", text_dim=8)).eval()
    with torch.no_grad():
        out = z(_xyz(1), torch.randn(3, 8))
    assert out.shape == (1, 3, 600) and out.abs().max() <= 1 + 1e-5
    with pytest.raises(ValueError, match="needs label embeddings"):
        z(_xyz(1))


def test_head_rejects_wrong_text_dim():
    m = OpenADModel(ModelConfig(text_dim=8))
    with pytest.raises(ValueError, match=r"must be \(m, 8\)"):
        m(_xyz(1), torch.randn(3, 9))


@pytest.mark.parametrize("kw,msg", [({"backbone": "x"}, "unknown backbone"), ({"head": "x"}, "unknown head"),
                                    ({"text_encoder": "x"}, "unknown text encoder"),
                                    ({"temperature": "x"}, "temperature")])
def test_config_validation(kw, msg):
    with pytest.raises(ValueError, match=msg):
        ModelConfig(**kw)


def test_class_weights_formula():
    w = class_weights(np.array([1000, 125, 8, 0]))
    np.testing.assert_allclose(w[:3].numpy(), [1.0, 2.0, 5.0], rtol=1e-6)
    assert w[3] == w[:3].max()
    with pytest.raises(ValueError):
        class_weights(np.array([-1, 2]))
    with pytest.raises(ValueError, match="all zero"):
        class_weights(np.zeros(3))


def test_weighted_nll_matches_hand_computation():
    logits = torch.tensor([[[2.0, 0.0], [0.0, 1.0]]])  # (B=1, m=2, N=2)
    target = torch.tensor([[0, 1]])
    w = torch.tensor([1.0, 3.0])
    lp = torch.log_softmax(logits, 1)
    expected = -(1.0 * lp[0, 0, 0] + 3.0 * lp[0, 1, 1]) / 4.0
    assert weighted_nll(logits, target, w).item() == pytest.approx(expected.item())


def test_embedding_regression_zero_at_target():
    text = torch.randn(3, 4)
    target = torch.tensor([[0, 2, 1]])
    emb = text[target[0]].T.unsqueeze(0) * 5  # (1, D, N) pointing at each target
    assert embedding_regression(emb, text, target).item() == pytest.approx(0.0, abs=1e-6)
    assert embedding_regression(-emb, text, target).item() == pytest.approx(4.0, abs=1e-5)


# ~5 s; learning through the real loss is also tested (2 s) by
# test_train.py::test_training_lowers_the_loss_and_learns
@pytest.mark.slow
def test_head_learns_a_toy_split():
    """A few steps of the real loss separate two labelled halves of a cloud."""
    torch.manual_seed(0)
    m = OpenADModel(ModelConfig(text_dim=8))
    text = torch.randn(2, 8)
    xyz = _xyz(4, 600)
    target = (xyz[..., 2] > 0).long()
    opt = torch.optim.Adam(m.parameters(), 1e-2)
    losses = []
    for _ in range(16):
        logits = m(xyz, text)
        loss = weighted_nll(logits, target)
        losses.append(loss.item())
        opt.zero_grad()
        loss.backward()
        opt.step()
    acc = (logits.argmax(1) == target).float().mean()
    assert acc > 0.9 and losses[-1] < losses[0] / 3
