"""The policy (LSTM layers + one linear layer) and the ways it is rolled out over a sequence."""

from __future__ import annotations

import torch
from torch import Tensor, nn

LayerWeights = tuple[Tensor, Tensor, Tensor, Tensor]  # w_ih, w_hh, b_ih, b_hh of one layer


class Policy(nn.Module):
    """nn.LSTM (tanh) with `layers` layers of `units`, then nn.Linear to the output values.
    Sequences are time-major: [steps, batch, values]."""

    def __init__(self, n_in: int, n_out: int, layers: int, units: int, dropout: float = 0.0) -> None:
        super().__init__()
        # dropout: on each LSTM layer's output but the last, in training only (nn.LSTM's own),
        # so the exported graph and every runtime are the same with or without it.
        self.lstm = nn.LSTM(n_in, units, layers, dropout=dropout if layers > 1 else 0.0)
        self.head = nn.Linear(units, n_out)
        self._initialise()

    def _initialise(self) -> None:
        """Initialisation for a deep stack. With PyTorch's default, U(±1/√units), each layer
        passes on about 0.3 of its input's scale (the gates start near 0.5), six layers about
        1e-3, and training first learns a clock instead of the dynamics: measured on the
        drawing demonstrations, 6x50 teacher forcing stayed at the mean-trajectory loss (1.4e-2)
        for 300 Adam steps. Input weights 4x wider keep the scale through the stack (3e-3 after
        200 steps); recurrent weights orthogonal per gate; biases zero, the forget gate's 1."""
        units = self.lstm.hidden_size
        for layer in range(self.lstm.num_layers):
            nn.init.uniform_(getattr(self.lstm, f"weight_ih_l{layer}"), -4 / units**0.5, 4 / units**0.5)
            for gate in getattr(self.lstm, f"weight_hh_l{layer}").data.split(units):
                nn.init.orthogonal_(gate)
            nn.init.zeros_(getattr(self.lstm, f"bias_hh_l{layer}"))
            bias = getattr(self.lstm, f"bias_ih_l{layer}")
            nn.init.zeros_(bias)
            nn.init.ones_(bias.data[units : 2 * units])  # PyTorch's gate order: input, forget, cell, output

    def forward(self, inputs: Tensor, state: tuple[Tensor, Tensor] | None = None) -> Tensor:
        """Teacher forcing: every step's input given, the state starting at `state` ((h, c),
        each [layers, batch, units]) or zeros."""
        hidden, _ = self.lstm(inputs, state)
        return self.head(hidden)

    def layer_weights(self) -> list[LayerWeights]:
        return [
            tuple(getattr(self.lstm, f"{name}_l{layer}") for name in ("weight_ih", "weight_hh", "bias_ih", "bias_hh"))
            for layer in range(self.lstm.num_layers)
        ]


def rollout(policy: Policy, recorded: Tensor, fed_back_from: int, reset_steps: int | None,
            state: tuple[Tensor, Tensor] | None = None) -> Tensor:
    """Steps the policy one 20 ms step at a time through `recorded` [steps, batch, n_in].

    Input columns `fed_back_from:` take the previous step's output columns of the same index
    (the policy's input and output layouts agree there); the other columns are always the
    recorded ones. Every `reset_steps` steps (and at step 0) the recorded input is put back;
    `reset_steps=None` puts it back at step 0 only (a free-running rollout).

    Uses torch.lstm_cell per layer with explicit (h, c): measured faster for this than nn.LSTM
    over 1-step chunks. `state` ((h, c), each [layers, batch, units]) starts it, zeros if None.
    Returns the outputs [steps, batch, n_out]."""
    weights = policy.layer_weights()
    dropout = policy.lstm.dropout if policy.training else 0.0
    batch = recorded.shape[1]
    units = policy.lstm.hidden_size
    if state is None:
        h = [recorded.new_zeros(batch, units) for _ in weights]
        c = [recorded.new_zeros(batch, units) for _ in weights]
    else:
        h, c = list(state[0].unbind(0)), list(state[1].unbind(0))
    outputs: list[Tensor] = []
    for step in range(recorded.shape[0]):
        x = recorded[step]
        if outputs and not (reset_steps is not None and step % reset_steps == 0):
            previous = outputs[-1]
            x = torch.cat((x[:, :fed_back_from], previous[:, fed_back_from:]), dim=1) if fed_back_from else previous
        for layer, layer_weights in enumerate(weights):
            h[layer], c[layer] = torch.lstm_cell(x, (h[layer], c[layer]), *layer_weights)
            x = h[layer]
            if dropout and layer + 1 < len(weights):  # as nn.LSTM applies it, so both paths train alike
                x = torch.nn.functional.dropout(x, dropout, training=True)
        outputs.append(policy.head(x))
    return torch.stack(outputs)


class SingleStep(nn.Module):
    """One 20 ms step with the state passed in and out, as the contract's graph:
    (state_in [1, n_in], h_in, c_in [layers, 1, units]) -> (state_out [1, n_out], h_out, c_out)."""

    def __init__(self, policy: Policy) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, state_in: Tensor, h_in: Tensor, c_in: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        hidden, (h_out, c_out) = self.policy.lstm(state_in.unsqueeze(0), (h_in, c_in))
        return self.policy.head(hidden[0]), h_out, c_out
