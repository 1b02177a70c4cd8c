"""PLMD diffusion: the mean-reverting SDE, denoising networks, two-stage training, completion.

Modules, in the order data flows through them:
- `sde`        MeanRevertingSDE: IR-SDE schedules, closed-form marginals, reverse steps (pure maths)
- `nets`       conditional UNet (no GroupNorm/self-attention) and SPADE / CNN / attention fusion
- `model`      variants (plmd, ir-sde, no-obstacle, strdiffusion), label <-> image codecs, PlmdModel
- `sample`     the two reverse chains in lockstep, full or strided schedules, sde or ode
- `checkpoint` config.json + model.safetensors + train_state.pt folders, validated on load
- `train`      stage 1 (obstacle net) then stage 2 (semantic net conditioned on c_{tau-1}), DDP
- `complete`   Completer: the plug-and-play API (label grids, visual maps or map tensors in memory)

Everything here imports torch; nothing outside diffusion/ needs to unless it completes maps.
"""
