#pragma once
// The live view's command token (docs/live-view.md): 128 random bits as 32 hex digits,
// written at every start to a file only the control socket's group can read, so the page
// lets in no one the socket would not.

#include <string>

#include "base/result.hpp"

namespace flockd::daemon {

// The file's default place: "web-token" in the socket's directory.
std::string default_token_path(const std::string& socket_path);

// A fresh token (getrandom), written with a newline to `path`, mode 0640, group `group`
// (empty: the process's), replacing the old one atomically (a reader never sees half a
// token). Returns the token.
Result<std::string> write_web_token(const std::string& path, const std::string& group);

}  // namespace flockd::daemon
