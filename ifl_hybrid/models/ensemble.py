"""An ensemble of independently trained models as one model: ``model.ensemble = K``.

K members of the same configuration (one network each), trained apart (centralised.train_on_files:
seeds seed .. seed + K - 1, so each draws its own initial weights and its own validation files to
stop on), are averaged: the ensemble's torque at every window is the mean of the members' torques,

    tau = mean_k (base_k + r_k * out_k) = base + sum_k (r_k / K) * out_k,

with, for the hybrid, ``base_k`` the shared prior plus member k's linear stage (the stage is linear in
its coefficients, so the mean of the stages is the stage with the mean coefficients) and ``r_k`` its
residual scale per joint; for the pure BRNN the decoding is affine per joint, so the mean of the
members' torques is the decoding of the mean of their outputs. The members' networks become one
``BRNN`` of K x H units (brnn.block_diagonal) whose head carries the gains ``r_k / (K r)``, r the
ensemble's residual scale (the members' mean). The result is an ordinary model of ``model.ensemble
= K``: its checkpoint, ``evaluate``, ``track``, the CasADi model and ``export`` need nothing else.
Averaging members stopped on different validation files makes the model less dependent on which
file a seed happened to hold out (studies/residual_design).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import torch

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models.brnn import block_diagonal
from ifl_hybrid.models.hybrid import BRNNModel, HybridModel


def average_members(members: Sequence[BRNNModel]) -> BRNNModel:
    """The model whose torque is the mean of the ``members``' (K >= 1 models of one configuration with
    ``ensemble = 1``, the same scaling, window and prior fit, each hybrid's stage fitted)."""
    if not members:
        raise ConfigError("an ensemble needs at least one member")
    first = members[0]
    cfg = first.config
    for m in members:
        if type(m) is not type(first) or m.config != cfg or m.window != first.window:
            raise ConfigError("ensemble members must share one model configuration and window")
        if m.scaling != first.scaling or m.prior_config != first.prior_config or m.prior_fit != first.prior_fit:
            raise ConfigError("ensemble members must share their scaling, prior choice and prior fit")
    if cfg.ensemble != 1:
        raise ConfigError(f"ensemble members are single networks (model.ensemble = 1), got {cfg.ensemble}")
    k = len(members)
    n = first.scaling.n
    gains = [torch.full((n,), 1.0 / k, dtype=torch.float64) for _ in members]
    with torch.random.fork_rng(devices=[]):  # the initial weights built here are all overwritten: draw nothing
        ens = type(first)(replace(cfg, ensemble=k), first.scaling, first.window, first.prior_config, first.prior_fit)
    if isinstance(first, HybridModel) and cfg.linear_stage:
        assert isinstance(ens, HybridModel)
        hybrids = [m for m in members if isinstance(m, HybridModel)]
        if not all(m.stage_fitted for m in hybrids):
            raise ConfigError("every ensemble member's linear stage must be fitted before averaging")
        scales = np.stack([m.residual_scale() for m in hybrids])          # (K, n), N m
        scale = scales.mean(0)
        gains = [torch.as_tensor(s / (k * scale)) for s in scales]
        ens.stage_coef.copy_(torch.stack([m.stage_coef for m in hybrids]).mean(0))
        ens.stage_scale.copy_(torch.as_tensor(scale))
    with torch.random.fork_rng(devices=[]):
        ens.net = block_diagonal([m.net for m in members], gains)  # the members' dtype; the stage stays float64
    return ens
