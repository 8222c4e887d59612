"""Prototype: a VALID NHWC float32 convolution through oneDNN (conv.cc, built by build.sh) with its VJP: the
forward, the input gradient and the weight gradient are three FFI calls. Not used by jaxplan; see README.md."""
import ctypes
import functools
import os

import jax
import jax.numpy as jnp
import numpy as np

_lib = ctypes.cdll.LoadLibrary(os.path.join(os.path.dirname(__file__), "libjaxplan_conv.so"))
for name, symbol in (("jaxplan_conv_forward", "JaxplanConvForward"),
                     ("jaxplan_conv_backward_data", "JaxplanConvBackwardData"),
                     ("jaxplan_conv_backward_weights", "JaxplanConvBackwardWeights")):
    jax.ffi.register_ffi_target(name, jax.ffi.pycapsule(getattr(_lib, symbol)), platform="cpu")


def _out_shape(x_shape, w_shape, stride):
    n, h, w, _ = x_shape
    kh, kw, _, o = w_shape
    return (n, (h - kh) // stride + 1, (w - kw) // stride + 1, o)


def _forward(x, w, stride):
    out = jax.ShapeDtypeStruct(_out_shape(x.shape, w.shape, stride), jnp.float32)
    return jax.ffi.ffi_call("jaxplan_conv_forward", out, vmap_method="sequential")(x, w, stride=np.int64(stride))


@functools.partial(jax.custom_vjp, nondiff_argnums=(2,))
def conv(x, w, stride):
    return _forward(x, w, stride)


def _conv_fwd(x, w, stride):
    return _forward(x, w, stride), (x, w)


def _conv_bwd(stride, residuals, dy):
    x, w = residuals
    dx = jax.ffi.ffi_call("jaxplan_conv_backward_data", jax.ShapeDtypeStruct(x.shape, jnp.float32),
                          vmap_method="sequential")(dy, w, stride=np.int64(stride))
    dw = jax.ffi.ffi_call("jaxplan_conv_backward_weights", jax.ShapeDtypeStruct(w.shape, jnp.float32),
                          vmap_method="sequential")(x, dy, stride=np.int64(stride))
    return dx, dw


conv.defvjp(_conv_fwd, _conv_bwd)
