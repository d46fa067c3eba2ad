#include "daemon/web_token.hpp"

#include <fcntl.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <optional>
#include <string_view>

#include "base/unique_fd.hpp"
#include "daemon/control_server.hpp"

namespace flockd::daemon {

std::string default_token_path(const std::string& socket_path) {
  constexpr std::string_view kSock = ".sock";
  std::string base = socket_path;
  if (base.size() > kSock.size() &&
      base.compare(base.size() - kSock.size(), kSock.size(), kSock) == 0) {
    base.resize(base.size() - kSock.size());
  }
  return base + ".web-token";
}

Result<std::string> write_web_token(const std::string& path, const std::string& group,
                                    unsigned socket_mode) {
  auto fail = [&](const std::string& what) -> Result<std::string> {
    return unexpected(path + ": " + what + ": " + std::strerror(errno));
  };
  unsigned char bytes[16];
  std::size_t got = 0;
  while (got < sizeof bytes) {
    const ssize_t n = ::getrandom(bytes + got, sizeof bytes - got, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return fail("getrandom");
    got += static_cast<std::size_t>(n);
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string token;
  for (unsigned char b : bytes) {
    token += kHex[b >> 4];
    token += kHex[b & 15];
  }
  std::optional<unsigned> gid;
  if (!group.empty()) {
    auto g = lookup_group(group);
    if (!g) return unexpected(path + ": " + g.error());
    gid = *g;
  }
  const std::string tmp = path + ".new";
  ::unlink(tmp.c_str());
  // Created 0600 and only then opened to the group: nobody else ever reads it.
  UniqueFd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0600));
  if (!fd.valid()) return fail("create");
  if (gid && ::fchown(fd.get(), static_cast<uid_t>(-1), *gid) != 0) {
    ::unlink(tmp.c_str());
    return fail("chown to group '" + group + "'");
  }
  // Readable by whom may use the socket, writable by no one but the daemon.
  if (::fchmod(fd.get(), static_cast<mode_t>(socket_mode & 0640)) != 0) {
    ::unlink(tmp.c_str());
    return fail("chmod");
  }
  const std::string line = token + "\n";
  if (::write(fd.get(), line.data(), line.size()) != static_cast<ssize_t>(line.size())) {
    ::unlink(tmp.c_str());
    return fail("write");
  }
  fd.reset();
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    ::unlink(tmp.c_str());
    return fail("rename");
  }
  return token;
}

}  // namespace flockd::daemon
