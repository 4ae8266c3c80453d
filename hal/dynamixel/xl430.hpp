// The XL430-W250's control table (e-Manual; ../shared/HARDWARE-FACTS.md): addresses and
// sizes, the hardware error bits and the units. Facts of the servo, shared by the backend
// and the emulator as the codec is; how each uses them is its own.
#pragma once

#include <cstdint>

namespace regait::hal::dynamixel::xl430 {

inline constexpr std::uint16_t kModelNumber = 1060;  // XL430-W250 (XM430-W350: 1020)

// EEPROM (writable only with torque off)
inline constexpr std::uint16_t kAddrModelNumber = 0;       // 2
inline constexpr std::uint16_t kAddrModelInformation = 2;  // 4
inline constexpr std::uint16_t kAddrFirmwareVersion = 6;   // 1
inline constexpr std::uint16_t kAddrId = 7;                // 1
inline constexpr std::uint16_t kAddrBaudRate = 8;          // 1: 0 9600, 1 57600, 2 115200, 3 1M, 4 2M, 5 3M, 6 4M, 7 4.5M
inline constexpr std::uint16_t kAddrReturnDelay = 9;       // 1, 2-µs units
inline constexpr std::uint16_t kAddrDriveMode = 10;        // 1
inline constexpr std::uint16_t kAddrOperatingMode = 11;    // 1: 3 = position
inline constexpr std::uint16_t kAddrShadowId = 12;         // 1
inline constexpr std::uint16_t kAddrProtocolType = 13;     // 1
inline constexpr std::uint16_t kAddrHomingOffset = 20;     // 4
inline constexpr std::uint16_t kAddrMovingThreshold = 24;  // 4
inline constexpr std::uint16_t kAddrTemperatureLimit = 31; // 1, °C
inline constexpr std::uint16_t kAddrMaxVoltage = 32;       // 2, 0.1 V
inline constexpr std::uint16_t kAddrMinVoltage = 34;       // 2, 0.1 V
inline constexpr std::uint16_t kAddrPwmLimit = 36;         // 2
inline constexpr std::uint16_t kAddrVelocityLimit = 44;    // 4
inline constexpr std::uint16_t kAddrMaxPosition = 48;      // 4
inline constexpr std::uint16_t kAddrMinPosition = 52;      // 4
inline constexpr std::uint16_t kAddrStartupConfig = 60;    // 1
inline constexpr std::uint16_t kAddrShutdown = 63;         // 1
// RAM
inline constexpr std::uint16_t kAddrTorqueEnable = 64;         // 1
inline constexpr std::uint16_t kAddrLed = 65;                  // 1
inline constexpr std::uint16_t kAddrStatusReturnLevel = 68;    // 1: 0 ping only, 1 + read, 2 all
inline constexpr std::uint16_t kAddrRegisteredInstruction = 69;// 1
inline constexpr std::uint16_t kAddrHardwareErrorStatus = 70;  // 1
inline constexpr std::uint16_t kAddrVelocityIGain = 76;        // 2
inline constexpr std::uint16_t kAddrVelocityPGain = 78;        // 2
inline constexpr std::uint16_t kAddrPositionDGain = 80;        // 2
inline constexpr std::uint16_t kAddrPositionIGain = 82;        // 2
inline constexpr std::uint16_t kAddrPositionPGain = 84;        // 2
inline constexpr std::uint16_t kAddrFeedforward2 = 88;         // 2
inline constexpr std::uint16_t kAddrFeedforward1 = 90;         // 2
inline constexpr std::uint16_t kAddrBusWatchdog = 98;          // 1, 20-ms units; -1 (0xFF): tripped
inline constexpr std::uint16_t kAddrGoalPwm = 100;             // 2
inline constexpr std::uint16_t kAddrGoalVelocity = 104;        // 4
inline constexpr std::uint16_t kAddrProfileAcceleration = 108; // 4
inline constexpr std::uint16_t kAddrProfileVelocity = 112;     // 4
inline constexpr std::uint16_t kAddrGoalPosition = 116;        // 4
inline constexpr std::uint16_t kAddrRealtimeTick = 120;        // 2, ms
inline constexpr std::uint16_t kAddrMoving = 122;              // 1
inline constexpr std::uint16_t kAddrMovingStatus = 123;        // 1
inline constexpr std::uint16_t kAddrPresentPwm = 124;          // 2
inline constexpr std::uint16_t kAddrPresentLoad = 126;         // 2, signed, 0.1 %
inline constexpr std::uint16_t kAddrPresentVelocity = 128;     // 4, signed, 0.229 rev/min
inline constexpr std::uint16_t kAddrPresentPosition = 132;     // 4
inline constexpr std::uint16_t kAddrVelocityTrajectory = 136;  // 4
inline constexpr std::uint16_t kAddrPositionTrajectory = 140;  // 4
inline constexpr std::uint16_t kAddrPresentInputVoltage = 144; // 2, 0.1 V
inline constexpr std::uint16_t kAddrPresentTemperature = 146;  // 1, °C
inline constexpr std::uint16_t kAddrBackupReady = 147;         // 1
// Indirect Address n (168 + 2(n-1), 2 bytes, RAM addresses 64..661) makes Indirect Data n
// (224 + n - 1, 1 byte) read and write that address: non-contiguous items read in one
// block. Writable only with torque off (DynamixelSDK's indirect_address example); RAM, so
// a reboot restores the defaults 224..251.
inline constexpr std::uint16_t kAddrIndirectAddress1 = 168;
inline constexpr std::uint16_t kAddrIndirectData1 = 224;
inline constexpr int kIndirectCount = 28;
inline constexpr std::uint16_t kTableSize = 252;  // addresses 0..251 (not the second indirect block, 578..661)

// Hardware Error Status (70) and Shutdown (63) bits.
inline constexpr std::uint8_t kErrorInputVoltage = 0x01;
inline constexpr std::uint8_t kErrorOverheating = 0x04;
inline constexpr std::uint8_t kErrorMotorEncoder = 0x08;
inline constexpr std::uint8_t kErrorElectricalShock = 0x10;
inline constexpr std::uint8_t kErrorOverload = 0x20;
inline constexpr std::uint8_t kDefaultShutdown = 0x34;  // overheating, electrical shock, overload

// Units.
inline constexpr int kTicksPerTurn = 4096;  // Present/Goal Position, 0..4095 in position mode
inline constexpr int kCentreTicks = 2048;
inline constexpr double kRpmPerVelocityUnit = 0.229;
inline constexpr double kLoadPerUnit = 0.001;  // Present Load: 0.1 % of the maximum torque

// Baud Rate register values, bit/s (0 for values it does not have).
constexpr long baud_of_register(int value) noexcept {
  switch (value) {
    case 0: return 9600;
    case 1: return 57600;
    case 2: return 115200;
    case 3: return 1000000;
    case 4: return 2000000;
    case 5: return 3000000;
    case 6: return 4000000;
    case 7: return 4500000;
  }
  return 0;
}

}  // namespace regait::hal::dynamixel::xl430
