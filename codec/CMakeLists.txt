# codec/: the FAP model and the MPEG-4 FBA bitstream. Standard library only.
add_library(facecast_codec
  src/fap.cpp
  src/fapu.cpp
  src/fap_frame.cpp
  src/fap_interpolation.cpp
  src/fap_track.cpp
  src/rate_plan.cpp
  src/arith.cpp
  src/syntax.cpp
  src/bit_chunk.cpp
  src/fba_encoder.cpp
  src/fba_decoder.cpp
)
add_library(facecast::codec ALIAS facecast_codec)
target_include_directories(facecast_codec PUBLIC include PRIVATE src)
