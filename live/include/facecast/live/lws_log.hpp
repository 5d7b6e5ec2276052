// libwebsockets' logging, set once per process for every server and client: errors only (its
// notices would fill a tool's output with one line per connection).
#pragma once

namespace facecast::live {

// Any thread, any number of times: the first call sets it (std::call_once).
void quiet_libwebsockets();

}  // namespace facecast::live
