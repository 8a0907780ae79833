#include "citymatch/nn/checkpoint.h"

#include <cstdint>
#include <cstring>
#include <deque>
#include <fstream>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/nn/pickle_vm.h"
#include "citymatch/nn/zip_archive.h"

namespace citymatch {
namespace {

using pickle::Kind;
using pickle::KindName;
using pickle::StorageFromId;
using pickle::Unpickler;
using pickle::Value;
using pickle::ValuePtr;

// Limits on a tensor's shape: torch itself handles no more dimensions than
// this in many kernels, and 2^40 elements (4 TiB of float32) is far beyond
// any checkpoint; a stride-0 view may legitimately exceed its storage.
constexpr size_t kMaxDims = 64;
constexpr int64_t kMaxNumel = int64_t{1} << 40;

// Storage bytes by key, filled by the format-specific readers.
using StorageMap = std::unordered_map<std::string, torch::Tensor>;

torch::Tensor MakeStorage(const std::string& path, const uint8_t* p, uint64_t nbytes,
                          torch::ScalarType dtype, const std::string& key) {
  const int64_t elem = static_cast<int64_t>(c10::elementSize(dtype));
  if (nbytes % elem != 0) {
    ThrowInputError(path, 0,
                    "storage " + key + " has " + std::to_string(nbytes) +
                        " bytes, not a multiple of " + std::to_string(elem));
  }
  // Own the bytes: the file buffer is freed when reading ends.
  torch::Tensor t = torch::empty({static_cast<int64_t>(nbytes / elem)}, torch::dtype(dtype));
  if (nbytes > 0) std::memcpy(t.data_ptr(), p, nbytes);
  return t;
}

torch::Tensor Materialize(const std::string& path, const std::string& name, const Value& t,
                          const StorageMap& storages) {
  const Value& s = *t.storage;
  auto it = storages.find(s.view_of.empty() ? s.s : s.view_of);
  if (it == storages.end()) ThrowInputError(path, 0, "storage " + s.s + " of " + name + " missing");
  torch::Tensor flat = it->second;
  if (flat.scalar_type() != s.dtype) {
    ThrowInputError(path, 0, "storage " + s.s + " is used with two element types");
  }
  const int64_t n = flat.numel();
  if (!s.view_of.empty()) {
    if (s.view_offset < 0 || s.numel < 0 || s.view_offset > n || s.numel > n - s.view_offset) {
      ThrowInputError(path, 0, "storage view " + s.view_of + " out of range");
    }
    flat = flat.narrow(0, s.view_offset, s.numel);
  }
  // The last element reached must lie inside the storage: checked here, not
  // left to as_strided, whose failure would be a crash on damaged files.
  // Every product and sum is checked, so no value in the file can wrap.
  if (t.sizes.size() > kMaxDims) {
    ThrowInputError(path, 0,
                    "tensor " + name + " has " + std::to_string(t.sizes.size()) +
                        " dimensions (at most " + std::to_string(kMaxDims) + ")");
  }
  if (t.offset < 0) {
    ThrowInputError(
        path, 0, "tensor " + name + " has a negative storage offset " + std::to_string(t.offset));
  }
  int64_t last = t.offset;
  int64_t numel = 1;
  bool empty = false;
  for (size_t d = 0; d < t.sizes.size(); ++d) {
    if (t.sizes[d] < 0 || t.strides[d] < 0) {
      ThrowInputError(path, 0,
                      "tensor " + name + " has a negative size or stride in dimension " +
                          std::to_string(d) + " (" + std::to_string(t.sizes[d]) + ", " +
                          std::to_string(t.strides[d]) + ")");
    }
    if (t.sizes[d] == 0) empty = true;
  }
  for (size_t d = 0; d < t.sizes.size() && !empty; ++d) {
    int64_t reach = 0;
    if (__builtin_mul_overflow(t.sizes[d] - 1, t.strides[d], &reach) ||
        __builtin_add_overflow(last, reach, &last) ||
        __builtin_mul_overflow(numel, t.sizes[d], &numel) || numel > kMaxNumel) {
      ThrowInputError(path, 0,
                      "tensor " + name + " has sizes or strides too large (dimension " +
                          std::to_string(d) + ": size " + std::to_string(t.sizes[d]) + ", stride " +
                          std::to_string(t.strides[d]) + ")");
    }
  }
  if (!empty && last >= flat.numel()) {
    ThrowInputError(path, 0,
                    "tensor " + name + " reaches past its storage (" + std::to_string(last + 1) +
                        " > " + std::to_string(flat.numel()) + " elements)");
  }
  if (empty) return torch::empty(t.sizes, torch::dtype(s.dtype));
  // A view into the shared storage, as torch.load gives it.
  return flat.as_strided(t.sizes, t.strides, t.offset);
}

bool SkippedKey(const std::string& key) {
  // Optimizer and scheduler states hold tensors too, but no model weights.
  return key.rfind("optimizer", 0) == 0 || key == "lr_schedulers";
}

void Flatten(const std::string& path, const ValuePtr& v, const std::string& prefix, int depth,
             const StorageMap& storages, StateDict* out) {
  if (depth > 32) ThrowInputError(path, 0, "containers nested too deep (a cycle?)");
  for (const auto& [k, value] : v->entries) {
    std::string key;
    if (k->kind == Kind::kStr)
      key = k->s;
    else if (k->kind == Kind::kInt)
      key = std::to_string(k->i);
    else
      continue;
    if (depth == 0 && SkippedKey(key)) continue;
    if (value->kind == Kind::kTensor) {
      (*out)[prefix + key] = Materialize(path, prefix + key, *value, storages);
    } else if (value->kind == Kind::kDict) {
      Flatten(path, value, prefix + key + ".", depth + 1, storages, out);
    }
  }
}

StateDict ToStateDict(const std::string& path, const ValuePtr& root, const StorageMap& storages) {
  if (root->kind == Kind::kObject) {
    const std::string cls = root->type && root->type->kind == Kind::kGlobal ? root->type->s : "?";
    ThrowInputError(
        path, 0,
        "holds a pickled Python object of class " + cls + " (a whole model?), not a state_dict");
  }
  if (root->kind == Kind::kTensor) {
    return {{"", Materialize(path, "", *root, storages)}};
  }
  if (root->kind != Kind::kDict) {
    ThrowInputError(
        path, 0,
        std::string("top-level object is a ") + KindName(root->kind) + ", not a state_dict");
  }
  StateDict out;
  Flatten(path, root, "", 0, storages, &out);
  return out;
}

// ---------------------------------------------------------------------------
// Zip format (torch >= 1.6): the pickle is "<archive>/data.pkl", storage <key>
// is "<archive>/data/<key>".

StateDict ReadZip(const std::string& path, const std::vector<uint8_t>& buf) {
  const zip::Directory entries = zip::ReadDirectory(path, buf);
  std::string prefix;
  bool found = false;
  for (const auto& [name, e] : entries) {
    const std::string tail = "data.pkl";
    if (name.size() >= tail.size() &&
        name.compare(name.size() - tail.size(), tail.size(), tail) == 0 &&
        (!found || name.size() < prefix.size() + tail.size())) {
      prefix = name.substr(0, name.size() - tail.size());
      found = true;
    }
  }
  if (!found) ThrowInputError(path, 0, "zip file without data.pkl: not a PyTorch checkpoint");
  auto bo = entries.find(prefix + "byteorder");
  if (bo != entries.end()) {
    const std::string order(reinterpret_cast<const char*>(&buf[bo->second.offset]),
                            bo->second.size);
    if (order != "little") ThrowInputError(path, 0, "unsupported byte order " + order);
  }
  const zip::Entry pkl = entries.at(prefix + "data.pkl");
  StorageMap storages;
  Unpickler* vm_ptr = nullptr;
  Unpickler vm(path, buf.data() + pkl.offset, pkl.size, [&](const ValuePtr& id) {
    ValuePtr s = StorageFromId(*vm_ptr, id);
    if (s->kind != Kind::kStorage || storages.count(s->s)) return s;
    auto it = entries.find(prefix + "data/" + s->s);
    if (it == entries.end()) ThrowInputError(path, 0, "storage data/" + s->s + " missing");
    const int64_t elem = static_cast<int64_t>(c10::elementSize(s->dtype));
    if (static_cast<uint64_t>(s->numel) > it->second.size / elem) {
      ThrowInputError(path, 0,
                      "storage data/" + s->s + " is shorter than its " + std::to_string(s->numel) +
                          " elements");
    }
    storages[s->s] =
        MakeStorage(path, buf.data() + it->second.offset, s->numel * elem, s->dtype, s->s);
    return s;
  });
  vm_ptr = &vm;
  ValuePtr root = vm.Load();
  return ToStateDict(path, root, storages);
}

// ---------------------------------------------------------------------------
// Legacy format (torch < 1.6, or _use_new_zipfile_serialization=False):
// pickles of the magic number, the protocol version, sys_info and the object,
// then a pickled list of storage keys, then per storage an int64 element
// count and the raw little-endian elements.

StateDict ReadLegacy(const std::string& path, const std::vector<uint8_t>& buf) {
  const uint8_t* data = buf.data();
  size_t pos = 0;
  std::deque<Unpickler> header_vms;  // outlive the values read from them
  auto run = [&](Unpickler::PersistentLoad load) {
    Unpickler& vm = header_vms.emplace_back(path, data + pos, buf.size() - pos, std::move(load));
    ValuePtr v = vm.Load();
    pos += vm.position();
    return v;
  };
  auto no_persistent = [&](const ValuePtr&) -> ValuePtr {
    ThrowInputError(path, 0, "unexpected persistent id in a legacy header");
  };
  ValuePtr magic = run(no_persistent);
  // 0x1950a86a20f9469cfc6c, little-endian, as LONG1 writes it.
  static const uint8_t kMagic[] = {0x6c, 0xfc, 0x9c, 0x46, 0xf9, 0x20, 0x6a, 0xa8, 0x50, 0x19};
  if (magic->kind != Kind::kBigInt ||
      magic->s != std::string(reinterpret_cast<const char*>(kMagic), sizeof(kMagic))) {
    ThrowInputError(path, 0, "pickle file without the PyTorch magic number: not a checkpoint");
  }
  ValuePtr version = run(no_persistent);
  if (version->kind != Kind::kInt || version->i != 1001) {
    ThrowInputError(path, 0,
                    "unsupported legacy protocol version " +
                        (version->kind == Kind::kInt ? std::to_string(version->i) : "?"));
  }
  ValuePtr sys_info = run(no_persistent);
  if (sys_info->kind == Kind::kDict) {
    for (const auto& [k, v] : sys_info->entries) {
      if (k->kind == Kind::kStr && k->s == "little_endian" && v->kind == Kind::kBool && !v->b) {
        ThrowInputError(path, 0, "big-endian checkpoint: unsupported");
      }
    }
  }
  std::unordered_map<std::string, ValuePtr> refs;  // root key -> a storage reference
  Unpickler* current = nullptr;
  Unpickler main(path, data + pos, buf.size() - pos, [&](const ValuePtr& id) {
    ValuePtr s = StorageFromId(*current, id);
    if (s->kind == Kind::kStorage) {
      const std::string& root = s->view_of.empty() ? s->s : s->view_of;
      if (s->view_of.empty() || !refs.count(root)) refs[root] = s;
    }
    return s;
  });
  current = &main;
  ValuePtr root = main.Load();
  pos += main.position();
  ValuePtr keys = run(no_persistent);
  if (keys->kind != Kind::kList) ThrowInputError(path, 0, "legacy storage key list missing");
  StorageMap storages;
  for (const auto& k : keys->items) {
    if (k->kind != Kind::kStr) ThrowInputError(path, 0, "legacy storage key is not a string");
    auto it = refs.find(k->s);
    if (it == refs.end()) ThrowInputError(path, 0, "legacy storage " + k->s + " has no type");
    const Value& ref = *it->second;
    if (buf.size() - pos < 8) ThrowInputError(path, 0, "truncated: storage " + k->s + " cut off");
    const uint64_t numel = zip::ReadLe(data + pos, 8);
    pos += 8;
    const uint64_t elem = c10::elementSize(ref.dtype);
    if (numel > (buf.size() - pos) / elem) {
      ThrowInputError(path, 0,
                      "truncated: storage " + k->s + " needs " + std::to_string(numel) +
                          " elements of " + std::to_string(elem) + " bytes, " +
                          std::to_string(buf.size() - pos) + " bytes left");
    }
    if (ref.view_of.empty() && static_cast<uint64_t>(ref.numel) != numel) {
      ThrowInputError(path, 0,
                      "storage " + k->s + " holds " + std::to_string(numel) +
                          " elements, its header says " + std::to_string(ref.numel));
    }
    storages[k->s] = MakeStorage(path, data + pos, numel * elem, ref.dtype, k->s);
    pos += numel * elem;
  }
  return ToStateDict(path, root, storages);
}

}  // namespace

StateDict ReadCheckpoint(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowInputError(path, 0, "cannot open checkpoint");
  in.seekg(0, std::ios::end);
  const std::streamoff length = in.tellg();
  in.seekg(0, std::ios::beg);
  if (length < 0) ThrowInputError(path, 0, "cannot read checkpoint");
  std::vector<uint8_t> buf(static_cast<size_t>(length));
  if (length > 0 && !in.read(reinterpret_cast<char*>(buf.data()), length)) {
    ThrowInputError(path, 0, "read error");
  }
  if (buf.size() < 4) ThrowInputError(path, 0, "file too short for a PyTorch checkpoint");
  if (zip::ReadLe(buf.data(), 4) == 0x04034b50) return ReadZip(path, buf);
  if (buf[0] == 0x80 && buf[1] >= 2 && buf[1] <= 5) return ReadLegacy(path, buf);
  if (buf.size() > 262 && std::memcmp(&buf[257], "ustar", 5) == 0) {
    ThrowInputError(path, 0, "tar checkpoint of torch < 0.4: unsupported, re-save it");
  }
  ThrowInputError(path, 0, "not a PyTorch checkpoint (magic " + pickle::Hex(buf.data(), 4) + ")");
}

StateDict SubDict(const StateDict& dict, const std::string& prefix) {
  StateDict out;
  for (auto it = dict.lower_bound(prefix); it != dict.end(); ++it) {
    if (it->first.compare(0, prefix.size(), prefix) != 0) break;
    out[it->first.substr(prefix.size())] = it->second;
  }
  return out;
}

}  // namespace citymatch
