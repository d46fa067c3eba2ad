#pragma once
// The live view's command token (docs/live-view.md): 128 random bits as 32 hex digits,
// written at every start to a file only the control socket's group can read, so the page
// lets in no one the socket would not.

#include <string>

#include "base/result.hpp"

namespace flockd::daemon {

// The file's default place: beside the socket, named after it (control.sock:
// control.web-token), so two daemons in one directory never share a token file.
std::string default_token_path(const std::string& socket_path);

// A fresh token (getrandom), written with a newline to `path`, group `group` (empty: the
// process's), mode the socket's without any write or execute bit (0660: 0640), replacing
// the old one atomically (a reader never sees half a token). Returns the token.
Result<std::string> write_web_token(const std::string& path, const std::string& group,
                                    unsigned socket_mode);

}  // namespace flockd::daemon
