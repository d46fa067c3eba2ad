#pragma once
// The simulated Crazyflie's memory subsystem (port 4): the memories a Crazyflie 2.1 without
// decks registers, in the firmware's registration order, and their count, info, reads and
// writes. Models src/modules/src/crtp_mem.c (memSettingsProcess, createInfoResponse,
// memReadProcess, memWriteProcess) and src/modules/src/mem.c (memoryRegisterHandler,
// memGetType, memRead, memWrite; the tester), firmware 2026.08. Registration order, from
// systemTask: the EEPROM (configblockInit), the trajectory memory (commanderInit), the tester
// (memInit), the deck memory (deckInit). So the trajectory memory is id 1, not 0: a ground
// station finds it by its type.
//
// An id at or above the count fails mem.c's ASSERT: the firmware stops its motors and resets
// (assertFail). on_packet reports it, and the Crazyflie reboots.
//
// Simplified: the EEPROM and the deck memory answer their info, but reads and writes of
// them fail (EIO); the firmware would reach the I2C EEPROM or the decks. The tester's reads
// are its pattern (address & 0xFF) and its writes are accepted.

#include <cstdint>

#include "crtp/packet.hpp"
#include "sim/onboard_trajectory.hpp"
#include "sim/packet_handling.hpp"
#include "sim/transmit_queue.hpp"

namespace flockd::sim {

struct MemoryCounters {
  std::uint64_t writes = 0;   // accepted writes to the trajectory memory
  std::uint64_t reads = 0;    // answered reads of the trajectory memory
  std::uint64_t refused = 0;  // reads and writes answered EIO
};

enum class MemoryOutcome { handled, unsupported, assert_failed };

class MemorySubsystem {
 public:
  explicit MemorySubsystem(TrajectoryMemory& trajectory) : trajectory_(trajectory) {}

  // One packet on port 4; its reply goes to `out`.
  MemoryOutcome on_packet(const crtp::CrtpPacket& p, TransmitQueue& out);
  const MemoryCounters& counters() const { return counters_; }

 private:
  TrajectoryMemory& trajectory_;
  MemoryCounters counters_;
};

}  // namespace flockd::sim
