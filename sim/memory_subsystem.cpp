#include "sim/memory_subsystem.hpp"

#include <algorithm>
#include <array>

#include "crtp/mem_codec.hpp"

namespace flockd::sim {

namespace {

using crtp::MemType;

struct Registered {
  MemType type;
  std::uint32_t size;
};

// A Crazyflie 2.1 without decks, in registration order (see the header).
constexpr std::array<Registered, 4> kMemories{{
    {MemType::eeprom, 0x1FFF},          // EEPROM_SIZE (eeprom.h)
    {MemType::trajectory, 4096},        // TRAJECTORY_MEMORY_SIZE
    {MemType::tester, 0x1000},          // MEM_TESTER_SIZE (mem.c)
    {MemType::deck, 0x10000000u * 5u},  // DECK_MEM_MAX_SIZE * (DECK_MAX_COUNT + 1)
}};
constexpr std::uint8_t kTrajectoryId = 1;
constexpr std::uint8_t kTesterId = 2;

}  // namespace

MemoryOutcome MemorySubsystem::on_packet(const crtp::CrtpPacket& p, TransmitQueue& out) {
  using namespace crtp;
  const auto valid = [](std::uint8_t id) { return id < kMemories.size(); };
  switch (p.channel()) {
    case kMemInfoChannel: {
      if (decode_mem_count_request(p)) {
        out.send(encode_mem_count_reply(static_cast<std::uint8_t>(kMemories.size())));
        return MemoryOutcome::handled;
      }
      const auto id = decode_mem_info_request(p);
      if (!id) return MemoryOutcome::unsupported;
      if (!valid(*id)) return MemoryOutcome::assert_failed;  // memGetType's ASSERT
      MemInfo info;
      info.type = kMemories[*id].type;
      info.size = kMemories[*id].size;
      out.send(encode_mem_info_reply({*id, info}));  // no serial: 8 zero bytes
      return MemoryOutcome::handled;
    }
    case kMemReadChannel: {
      const auto rq = decode_mem_read_request(p);
      // More than 24 bytes would overrun the firmware's reply: not modelled.
      if (!rq || rq->length > kMemMaxRead) return MemoryOutcome::unsupported;
      if (!valid(rq->id)) return MemoryOutcome::assert_failed;
      MemReadReply reply{rq->id, rq->address, kMemStatusIoError, {}};
      std::array<std::uint8_t, kMemMaxRead> data{};
      const std::uint64_t end = std::uint64_t{rq->address} + rq->length;
      if (rq->id == kTrajectoryId && end <= trajectory_.size()) {
        std::copy_n(trajectory_.begin() + rq->address, rq->length, data.begin());
        reply.status = kMemStatusOk;
        ++counters_.reads;
      } else if (rq->id == kTesterId) {  // handleMemTesterRead: the address's low byte
        for (std::size_t i = 0; i < rq->length; ++i) {
          data[i] = static_cast<std::uint8_t>((rq->address + i) & 0xFF);
        }
        reply.status = kMemStatusOk;
      }
      if (reply.status == kMemStatusOk) {
        reply.data = *SmallBytes<kMemMaxRead>::from(std::span(data).first(rq->length));
      } else {
        ++counters_.refused;
      }
      out.send(encode_mem_read_reply(reply));
      return MemoryOutcome::handled;
    }
    case kMemWriteChannel: {
      const auto rq = decode_mem_write_request(p);
      if (!rq) return MemoryOutcome::unsupported;
      if (!valid(rq->id)) return MemoryOutcome::assert_failed;
      MemWriteReply reply{rq->id, rq->address, kMemStatusIoError};
      const auto data = rq->data.span();
      // crtpCommanderHighLevelWriteTrajectory: all of it inside the memory, or nothing.
      if (rq->id == kTrajectoryId &&
          std::uint64_t{rq->address} + data.size() <= trajectory_.size()) {
        std::copy(data.begin(), data.end(), trajectory_.begin() + rq->address);
        reply.status = kMemStatusOk;
        ++counters_.writes;
      } else if (rq->id == kTesterId) {
        reply.status = kMemStatusOk;
      } else {
        ++counters_.refused;
      }
      out.send(encode_mem_write_reply(reply));
      return MemoryOutcome::handled;
    }
    default:
      return MemoryOutcome::unsupported;
  }
}

}  // namespace flockd::sim
