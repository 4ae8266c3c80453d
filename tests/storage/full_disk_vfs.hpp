// A SQLite VFS that wraps the default one and fails writes with SQLITE_FULL once a
// byte budget is spent: a full disk, without needing a small filesystem (or root).
#pragma once

#include <sqlite3.h>

#include <atomic>
#include <stdexcept>

namespace regait::storage::testing {

class FullDiskVfs {
 public:
  static constexpr const char* kName = "regait_full_disk";

  // Registers the VFS once (not as the default).
  static void install() {
    static const bool installed = [] {
      real() = sqlite3_vfs_find(nullptr);
      if (real() == nullptr) throw std::runtime_error("no default VFS");
      static sqlite3_vfs vfs = *real();
      vfs.zName = kName;
      vfs.szOsFile = static_cast<int>(sizeof(File)) + real()->szOsFile;
      vfs.pNext = nullptr;
      vfs.xOpen = open;
      vfs.xDelete = [](sqlite3_vfs*, const char* name, int sync) { return real()->xDelete(real(), name, sync); };
      vfs.xAccess = [](sqlite3_vfs*, const char* name, int flags, int* out) {
        return real()->xAccess(real(), name, flags, out);
      };
      vfs.xFullPathname = [](sqlite3_vfs*, const char* name, int n, char* out) {
        return real()->xFullPathname(real(), name, n, out);
      };
      vfs.xRandomness = [](sqlite3_vfs*, int n, char* out) { return real()->xRandomness(real(), n, out); };
      vfs.xSleep = [](sqlite3_vfs*, int us) { return real()->xSleep(real(), us); };
      vfs.xCurrentTime = [](sqlite3_vfs*, double* now) { return real()->xCurrentTime(real(), now); };
      vfs.xGetLastError = [](sqlite3_vfs*, int n, char* out) { return real()->xGetLastError(real(), n, out); };
      vfs.xCurrentTimeInt64 = [](sqlite3_vfs*, sqlite3_int64* now) {
        return real()->xCurrentTimeInt64(real(), now);
      };
      // Dynamic loading and system-call overrides are not needed by the tests.
      vfs.xDlOpen = nullptr;
      vfs.xDlError = nullptr;
      vfs.xDlSym = nullptr;
      vfs.xDlClose = nullptr;
      vfs.xSetSystemCall = nullptr;
      vfs.xGetSystemCall = nullptr;
      vfs.xNextSystemCall = nullptr;
      return sqlite3_vfs_register(&vfs, 0) == SQLITE_OK;
    }();
    if (!installed) throw std::runtime_error("cannot register the full-disk VFS");
  }

  // Bytes that may still be written (all files: database, WAL, journals); < 0 = no limit.
  static void set_budget(long long bytes) { budget() = bytes; }
  static long long written() { return written_bytes(); }

 private:
  struct File {
    sqlite3_file base;
    sqlite3_file* real;  // the wrapped file, stored right after this struct
  };

  static sqlite3_vfs*& real() {
    static sqlite3_vfs* vfs = nullptr;
    return vfs;
  }
  static std::atomic<long long>& budget() {
    static std::atomic<long long> bytes{-1};
    return bytes;
  }
  static std::atomic<long long>& written_bytes() {
    static std::atomic<long long> bytes{0};
    return bytes;
  }
  static sqlite3_file* inner(sqlite3_file* file) { return reinterpret_cast<File*>(file)->real; }

  static int write(sqlite3_file* file, const void* data, int amount, sqlite3_int64 offset) {
    long long left = budget().load();
    while (left >= 0) {
      if (left < amount) return SQLITE_FULL;
      if (budget().compare_exchange_weak(left, left - amount)) break;
    }
    written_bytes() += amount;
    return inner(file)->pMethods->xWrite(inner(file), data, amount, offset);
  }

  static const sqlite3_io_methods* methods(int version) {
    static sqlite3_io_methods wrapped = [] {
      sqlite3_io_methods m{};
      m.xClose = [](sqlite3_file* f) { return inner(f)->pMethods->xClose(inner(f)); };
      m.xRead = [](sqlite3_file* f, void* p, int n, sqlite3_int64 o) { return inner(f)->pMethods->xRead(inner(f), p, n, o); };
      m.xWrite = write;
      m.xTruncate = [](sqlite3_file* f, sqlite3_int64 size) { return inner(f)->pMethods->xTruncate(inner(f), size); };
      m.xSync = [](sqlite3_file* f, int flags) { return inner(f)->pMethods->xSync(inner(f), flags); };
      m.xFileSize = [](sqlite3_file* f, sqlite3_int64* size) { return inner(f)->pMethods->xFileSize(inner(f), size); };
      m.xLock = [](sqlite3_file* f, int lock) { return inner(f)->pMethods->xLock(inner(f), lock); };
      m.xUnlock = [](sqlite3_file* f, int lock) { return inner(f)->pMethods->xUnlock(inner(f), lock); };
      m.xCheckReservedLock = [](sqlite3_file* f, int* out) { return inner(f)->pMethods->xCheckReservedLock(inner(f), out); };
      m.xFileControl = [](sqlite3_file* f, int op, void* arg) { return inner(f)->pMethods->xFileControl(inner(f), op, arg); };
      m.xSectorSize = [](sqlite3_file* f) { return inner(f)->pMethods->xSectorSize(inner(f)); };
      m.xDeviceCharacteristics = [](sqlite3_file* f) { return inner(f)->pMethods->xDeviceCharacteristics(inner(f)); };
      m.xShmMap = [](sqlite3_file* f, int region, int size, int extend, void volatile** out) {
        return inner(f)->pMethods->xShmMap(inner(f), region, size, extend, out);
      };
      m.xShmLock = [](sqlite3_file* f, int offset, int n, int flags) { return inner(f)->pMethods->xShmLock(inner(f), offset, n, flags); };
      m.xShmBarrier = [](sqlite3_file* f) { inner(f)->pMethods->xShmBarrier(inner(f)); };
      m.xShmUnmap = [](sqlite3_file* f, int del) { return inner(f)->pMethods->xShmUnmap(inner(f), del); };
      m.xFetch = [](sqlite3_file* f, sqlite3_int64 o, int n, void** out) { return inner(f)->pMethods->xFetch(inner(f), o, n, out); };
      m.xUnfetch = [](sqlite3_file* f, sqlite3_int64 o, void* p) { return inner(f)->pMethods->xUnfetch(inner(f), o, p); };
      return m;
    }();
    // Offer only what the wrapped file offers (shm needs version >= 2, mmap 3).
    static sqlite3_io_methods by_version[4];
    by_version[version] = wrapped;
    by_version[version].iVersion = version;
    return &by_version[version];
  }

  static int open(sqlite3_vfs*, sqlite3_filename name, sqlite3_file* file, int flags, int* out_flags) {
    auto* wrapper = reinterpret_cast<File*>(file);
    wrapper->real = reinterpret_cast<sqlite3_file*>(wrapper + 1);
    wrapper->base.pMethods = nullptr;
    const int rc = real()->xOpen(real(), name, wrapper->real, flags, out_flags);
    if (wrapper->real->pMethods != nullptr) {
      const int version = wrapper->real->pMethods->iVersion;
      wrapper->base.pMethods = methods(version < 0 ? 0 : (version > 3 ? 3 : version));
    }
    return rc;
  }
};

}  // namespace regait::storage::testing
