#include "facecast/live/lws_log.hpp"

#include <libwebsockets.h>

#include <mutex>

namespace facecast::live {

void quiet_libwebsockets() {
    static std::once_flag once;
    std::call_once(once, [] { lws_set_log_level(LLL_ERR, nullptr); });
}

}  // namespace facecast::live
