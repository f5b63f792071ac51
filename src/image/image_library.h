// Loading the image codec module (codec.h says why it is a module). Every image call loads it
// on first use; a design asks for it ahead, so that the loading runs beside its solve.
#pragma once

namespace caustica {

class ImageCodec;

/// Starts loading the codec on a thread of its own at idle priority (it then takes only the
/// time a core would otherwise idle), unless loading has started. Returns at once; throws
/// IoError, before anything is written, when the module is not beside the program.
void loadImageCodecAhead();

/// The codec, loading it here if nothing has started to (or waiting for the load ahead).
/// Throws IoError when the module is missing or cannot be loaded.
const ImageCodec& imageCodec();

}  // namespace caustica
