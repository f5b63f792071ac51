// Bundled scenes with images caustica draws itself (no third-party pictures).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "image/image.h"

namespace caustica {

/// The names `writeExample` accepts.
std::vector<std::string> exampleNames();

/// Writes scene.json and its images into `dir`; returns the scene file's path.
/// Throws InputError for an unknown name.
std::string writeExample(const std::string& name, const std::string& dir);

/// Rasterises a shape given by `inside(x, y)` over [-1, 1]^2 (y up) at `size` x `size`,
/// 4x4 supersampled, values in [0, 1].
Image drawShape(int size, const std::function<bool(double, double)>& inside);

/// Writes an 8-bit grey PNG of values in [0, 1] (taken as linear light, sRGB-encoded).
void writeGreyPng(const std::string& path, const Image& img);

}  // namespace caustica
