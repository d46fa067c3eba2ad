// The live view's token file: fresh at every start, 32 hex digits, readable by the owner
// and the group only, never half-written.
#include <doctest/doctest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <fstream>
#include <string>

#include "daemon/web_token.hpp"

namespace {

using namespace flockd;

TEST_CASE("web token: the socket's mode without write, 32 hex digits, a new one every time") {
  char dir[] = "/tmp/flockd-token-XXXXXX";
  REQUIRE(::mkdtemp(dir) != nullptr);
  const std::string path = std::string(dir) + "/control.web-token";
  CHECK(daemon::default_token_path(std::string(dir) + "/control.sock") == path);
  CHECK(daemon::default_token_path("/tmp/flockd-socket") == "/tmp/flockd-socket.web-token");
  auto a = daemon::write_web_token(path, "", 0660);
  REQUIRE(a.has_value());
  CHECK(a->size() == 32);
  CHECK(a->find_first_not_of("0123456789abcdef") == std::string::npos);
  struct stat st {};
  REQUIRE(::stat(path.c_str(), &st) == 0);
  CHECK((st.st_mode & 0777) == 0640);
  std::ifstream in(path);
  std::string line;
  REQUIRE(std::getline(in, line));
  CHECK(line == *a);
  auto b = daemon::write_web_token(path, "", 0660);
  REQUIRE(b.has_value());
  CHECK(*b != *a);
  CHECK(::access((path + ".new").c_str(), F_OK) != 0);  // no temporary left behind
  // A socket for its owner alone: so is the token.
  auto own = daemon::write_web_token(path, "", 0600);
  REQUIRE(own.has_value());
  REQUIRE(::stat(path.c_str(), &st) == 0);
  CHECK((st.st_mode & 0777) == 0600);
  auto bad = daemon::write_web_token(path, "no-such-group-here", 0660);
  REQUIRE_FALSE(bad.has_value());
  CHECK(bad.error().find("unknown group 'no-such-group-here'") != std::string::npos);
  auto nowhere = daemon::write_web_token(std::string(dir) + "/missing/web-token", "", 0660);
  CHECK_FALSE(nowhere.has_value());
  ::unlink(path.c_str());
  ::rmdir(dir);
}

}  // namespace
