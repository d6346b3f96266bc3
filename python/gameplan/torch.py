"""An equilibrium inside a PyTorch graph: `gameplan.torch.equilibrium(theta, scene, paths)`.

The forward pass solves the game with the parameters at `paths` set to `theta` (and refines the
answer by Newton steps on the potential's KKT conditions, so that finite differences of it are
meaningful); the backward pass is one adjoint solve with the factored KKT matrix
(`Result.vjp`), whatever the number of parameters. Needs Debian's python3-torch; `import
gameplan` works without it.
"""
from __future__ import annotations

import numpy as np
import torch

import gameplan
from gameplan import _core

__all__ = ["equilibrium", "Equilibrium"]


class Equilibrium(torch.autograd.Function):
    """theta (P,) -> the equilibrium's joint states ((T+1) x sum n); see equilibrium()."""

    @staticmethod
    def forward(ctx, theta, scene, paths, refine, solve_kwargs):
        values = theta.detach().to("cpu", torch.float64).numpy()
        s = scene.with_parameters(dict(zip(paths, values.tolist())))
        r = gameplan.solve(s, certify=False, **solve_kwargs)
        if not r.converged:
            raise RuntimeError(f"gameplan.torch: the equilibrium solve did not converge ({r.status})")
        X, U = r._core.states, r._core.controls
        if refine:
            X, U = _core.refine(s._document(), s.source, X, U, int(refine))
        ctx.sensitivity = _core.Sensitivity(s._document(), s.source, list(paths), X, U)
        ctx.controls_shape = np.asarray(U).shape
        return torch.as_tensor(np.ascontiguousarray(np.asarray(X).T), dtype=theta.dtype, device=theta.device)

    @staticmethod
    def backward(ctx, grad_states):
        g = grad_states.detach().to("cpu", torch.float64).numpy().T
        grads = ctx.sensitivity.vjp(np.ascontiguousarray(g), np.zeros(ctx.controls_shape))
        return (torch.as_tensor(np.asarray(grads), dtype=grad_states.dtype, device=grad_states.device),
                None, None, None, None)


def equilibrium(theta: torch.Tensor, scene: "gameplan.Scenario", paths, *, refine: int = 2, **solve_kwargs):
    """The equilibrium's joint states ((T+1) x sum n, the agents' states side by side as in
    Result.states) as a differentiable function of the parameters `theta` at `paths`.

    refine: Newton steps on the KKT conditions after the solve (0: the solver's answer as it is).
    solve_kwargs go to gameplan.solve (solver, backend, seed, ...).
    """
    paths = list(paths)
    if theta.dim() != 1 or theta.numel() != len(paths):
        raise ValueError(f"theta: expected a vector of {len(paths)} values (one per path), got shape {tuple(theta.shape)}")
    return Equilibrium.apply(theta, scene, tuple(paths), refine, solve_kwargs)
