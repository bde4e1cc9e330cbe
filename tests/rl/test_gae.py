"""GAE against hand-worked numbers."""

import torch

from cenav.rl.gae import compute_gae, normalize_advantages


def test_gae_matches_hand_worked_numbers_with_a_done_in_the_middle():
    # One env, T=3, gamma=0.5, lam=0.5; episode ends after step 1 (index 1).
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    values = torch.tensor([[0.5], [1.0], [2.0]])
    dones = torch.tensor([[False], [True], [False]])
    last = torch.tensor([4.0])
    adv, ret = compute_gae(rewards, values, dones, last, gamma=0.5, lam=0.5)
    # t=2: delta = 3 + 0.5*4 - 2 = 3;                 A2 = 3
    # t=1: delta = 2 + 0 - 1 = 1 (done cuts V and A);  A1 = 1
    # t=0: delta = 1 + 0.5*1.0 - 0.5 = 1;             A0 = 1 + 0.25*1 = 1.25
    torch.testing.assert_close(adv[:, 0], torch.tensor([1.25, 1.0, 3.0]))
    torch.testing.assert_close(ret[:, 0], torch.tensor([1.75, 2.0, 5.0]))


def test_gae_is_independent_per_env():
    rewards = torch.tensor([[1.0, 0.0], [1.0, 0.0]])
    values = torch.zeros(2, 2)
    dones = torch.zeros(2, 2, dtype=torch.bool)
    adv, _ = compute_gae(rewards, values, dones, torch.zeros(2), gamma=1.0, lam=1.0)
    torch.testing.assert_close(adv, torch.tensor([[2.0, 0.0], [1.0, 0.0]]))


def test_normalized_advantages_have_zero_mean_unit_std():
    a = normalize_advantages(torch.tensor([1.0, 2.0, 3.0, 10.0]))
    assert abs(float(a.mean())) < 1e-6
    assert abs(float(a.std()) - 1.0) < 1e-4
