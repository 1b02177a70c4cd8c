"""PLMD diffusion: the mean-reverting SDE, denoising networks, two-stage training, completion.

Modules, in the order data flows through them:
- `config`     every setting (ModelConfig, TrainConfig, variants, architectures); no torch
- `sde`        MeanRevertingSDE: IR-SDE schedules, closed-form marginals, posterior steps (pure maths)
- `nets`       conditional UNet (no GroupNorm/self-attention) and SPADE / CNN / attention fusion
- `model`      variants (plmd, ir-sde, no-obstacle, strdiffusion, oneshot), label <-> image codecs,
               image or categorical heads, PlmdModel
- `sample`     the two reverse chains in lockstep, full or strided schedules, sde or ode
- `device`     torch device and autocast precision (bf16 where the hardware has it)
- `checkpoint` config.json + model.safetensors + train_state.pt folders, validated on load
- `train`      stage 1 (obstacle net) then stage 2 (semantic net conditioned on c_{tau-1}), DDP
- `complete`   Completer: the plug-and-play API (label grids or map tensors in memory)

`config` and reading a checkpoint's config.json need no torch; everything else imports it, and
nothing outside diffusion/ needs to unless it completes maps.
"""
