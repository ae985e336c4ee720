"""Import torchvision on this machine's CPU-only torch (imported before lerobot in ``.venv-lerobot``).

The torchvision wheel here (0.28.0, the release paired with torch 2.13) is the CUDA build: its C ops library needs
``libc10_cuda.so``, which the CPU torch lacks, so the library does not load and torchvision's own fake-kernel
registrations for those ops (``torchvision::nms`` ...) raise at import. LeRobot's dataset reader imports
torchvision only for image transforms, which a dataset of vectors never calls. While torchvision is imported,
a registration for an op that does not exist is skipped; every other registration is made as usual.
"""

import torch
import torch.library

_register_fake = torch.library.register_fake


def _lenient(op, func=None, /, *args, **kwargs):
    if func is not None:
        try:
            return _register_fake(op, func, *args, **kwargs)
        except RuntimeError:
            return func

    def deco(f):
        try:
            return _register_fake(op, *args, **kwargs)(f)
        except RuntimeError:
            return f
    return deco


torch.library.register_fake = _lenient
try:
    import torchvision  # noqa: F401
finally:
    torch.library.register_fake = _register_fake
