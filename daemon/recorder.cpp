#include "daemon/recorder.hpp"

#include <cerrno>
#include <cstring>

namespace flockd::daemon {

Result<std::unique_ptr<Recorder>> Recorder::open(const std::string& path, double flush_interval_s) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return unexpected("cannot write " + path + ": " + std::strerror(errno));
  std::unique_ptr<Recorder> r(new Recorder(f, path, flush_interval_s));
  const char* header = "t,who,state,role,link,x,y,z,yaw,vx,vy,vz,px,py,pz,pvx,pvy,pvz,vbat\n";
  r->row(header, static_cast<int>(std::strlen(header)));
  r->flush();
  return r;
}

Recorder::Recorder(std::FILE* f, std::string path, double flush_interval_s)
    : file_(f), path_(std::move(path)), flush_interval_s_(flush_interval_s) {
  // Our own buffer size: a tick of 50 drones fits, and flushes are ours to time.
  std::setvbuf(file_, nullptr, _IOFBF, 1 << 16);
}

Recorder::~Recorder() {
  if (file_) {
    flush();
    std::fclose(file_);
  }
}

void Recorder::row(const char* line, int length) {
  if (length <= 0) {
    ++errors_;
    return;
  }
  if (std::fwrite(line, 1, static_cast<std::size_t>(length), file_) !=
      static_cast<std::size_t>(length)) {
    ++errors_;
  }
  ++rows_;
}

void Recorder::vc(double t, std::string_view state, const formation::VcState& v) {
  char buf[320];
  const int n =
      std::snprintf(buf, sizeof buf, "%.3f,vc,%.*s,,,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,,,,,,,\n",
                    t, static_cast<int>(state.size()), state.data(), v.position.x(), v.position.y(),
                    v.position.z(), v.yaw, v.velocity.x(), v.velocity.y(), v.velocity.z());
  row(buf, n < static_cast<int>(sizeof buf) ? n : -1);
}

void Recorder::drone(double t, std::string_view name, std::string_view role, std::string_view link,
                     const formation::Reference& r, const std::optional<formation::Vec3>& p,
                     const std::optional<formation::Vec3>& v, std::optional<double> vbat) {
  char buf[400];
  int n = std::snprintf(buf, sizeof buf, "%.3f,%.*s,,%.*s,%.*s,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,",
                        t, static_cast<int>(name.size()), name.data(),
                        static_cast<int>(role.size()), role.data(), static_cast<int>(link.size()),
                        link.data(), r.position.x(), r.position.y(), r.position.z(), r.yaw,
                        r.velocity.x(), r.velocity.y(), r.velocity.z());
  if (n > 0 && n < static_cast<int>(sizeof buf)) {
    const int room = static_cast<int>(sizeof buf) - n;
    int m = 0;
    if (p && v) {
      m = std::snprintf(buf + n, static_cast<std::size_t>(room), "%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,",
                        p->x(), p->y(), p->z(), v->x(), v->y(), v->z());
    } else if (p) {
      m = std::snprintf(buf + n, static_cast<std::size_t>(room), "%.4f,%.4f,%.4f,,,,", p->x(),
                        p->y(), p->z());
    } else {
      m = std::snprintf(buf + n, static_cast<std::size_t>(room), ",,,,,,");
    }
    n = (m > 0 && m < room) ? n + m : -1;
    if (n > 0) {
      const int left = static_cast<int>(sizeof buf) - n;
      const int k = vbat ? std::snprintf(buf + n, static_cast<std::size_t>(left), "%.3f\n", *vbat)
                         : std::snprintf(buf + n, static_cast<std::size_t>(left), "\n");
      n = (k > 0 && k < left) ? n + k : -1;
    }
  } else {
    n = -1;
  }
  row(buf, n);
}

void Recorder::end_tick(double t) {
  if (t - last_flush_ >= flush_interval_s_) {
    flush();
    last_flush_ = t;
  }
}

void Recorder::flush() {
  if (std::fflush(file_) != 0) ++errors_;
}

}  // namespace flockd::daemon
