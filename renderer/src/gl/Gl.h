#pragma once
// The one place GL and EGL headers enter the renderer. epoxy resolves entry points at run time,
// so the same binary runs on Mesa (llvmpipe) and NVIDIA's EGL device platform.
#include <epoxy/egl.h>
#include <epoxy/gl.h>
