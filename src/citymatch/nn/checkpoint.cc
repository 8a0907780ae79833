#include "citymatch/nn/checkpoint.h"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <memory>
#include <sstream>
#include <unordered_map>
#include <utility>
#include <vector>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

// ---------------------------------------------------------------------------
// Object model of the pickle machine. One tagged struct keeps the machine
// small; checkpoints hold a few thousand objects, so its size does not matter.

enum class Kind {
  kNone,
  kBool,
  kInt,
  kBigInt,  // LONG1 / LONG4 wider than 64 bits (the legacy magic number)
  kFloat,
  kStr,
  kBytes,
  kList,
  kTuple,
  kDict,
  kGlobal,   // a class or function named by GLOBAL / STACK_GLOBAL
  kObject,   // an instance of a class this reader does not model
  kStorage,  // a persistent id resolved to a storage reference
  kTensor,
};

struct Value;
using ValuePtr = std::shared_ptr<Value>;

struct Value {
  Kind kind = Kind::kNone;
  bool b = false;
  int64_t i = 0;
  double f = 0.0;
  std::string s;  // str, bytes, big int bytes, global "module.name", storage key
  std::vector<ValuePtr> items;                             // list, tuple, object args
  std::vector<std::pair<ValuePtr, ValuePtr>> entries;      // dict (insertion order)
  ValuePtr type;                                           // object class
  // Storage reference (kStorage) and tensor metadata (kTensor).
  torch::ScalarType dtype = torch::kFloat;
  int64_t numel = 0;
  std::string view_of;  // legacy storage views: the root storage key
  int64_t view_offset = 0;
  ValuePtr storage;  // kTensor: its kStorage
  int64_t offset = 0;
  std::vector<int64_t> sizes, strides;
};

ValuePtr Make(Kind kind) {
  auto v = std::make_shared<Value>();
  v->kind = kind;
  return v;
}

ValuePtr MakeInt(int64_t i) {
  auto v = Make(Kind::kInt);
  v->i = i;
  return v;
}

ValuePtr MakeStr(Kind kind, std::string s) {
  auto v = Make(kind);
  v->s = std::move(s);
  return v;
}

const char* KindName(Kind kind) {
  switch (kind) {
    case Kind::kNone: return "None";
    case Kind::kBool: return "bool";
    case Kind::kInt: return "int";
    case Kind::kBigInt: return "int";
    case Kind::kFloat: return "float";
    case Kind::kStr: return "str";
    case Kind::kBytes: return "bytes";
    case Kind::kList: return "list";
    case Kind::kTuple: return "tuple";
    case Kind::kDict: return "dict";
    case Kind::kGlobal: return "class";
    case Kind::kObject: return "object";
    case Kind::kStorage: return "storage";
    case Kind::kTensor: return "tensor";
  }
  return "?";
}

std::string Hex(const uint8_t* p, size_t n) {
  static const char* digits = "0123456789abcdef";
  std::string out = "0x";
  for (size_t k = 0; k < n; ++k) {
    out += digits[p[k] >> 4];
    out += digits[p[k] & 15];
  }
  return out;
}

// Storage class names as torch.save writes them, with their element types.
// CUDA storage classes of old legacy files map to the same CPU types.
bool StorageDtype(std::string name, torch::ScalarType* dtype) {
  const std::string cuda = "torch.cuda.";
  if (name.compare(0, cuda.size(), cuda) == 0) name = "torch." + name.substr(cuda.size());
  static const std::unordered_map<std::string, torch::ScalarType> kTypes = {
      {"torch.FloatStorage", torch::kFloat},      {"torch.DoubleStorage", torch::kDouble},
      {"torch.HalfStorage", torch::kHalf},        {"torch.BFloat16Storage", torch::kBFloat16},
      {"torch.LongStorage", torch::kLong},        {"torch.IntStorage", torch::kInt},
      {"torch.ShortStorage", torch::kShort},      {"torch.CharStorage", torch::kChar},
      {"torch.ByteStorage", torch::kByte},        {"torch.BoolStorage", torch::kBool},
  };
  auto it = kTypes.find(name);
  if (it == kTypes.end()) return false;
  *dtype = it->second;
  return true;
}

// ---------------------------------------------------------------------------
// The pickle machine. Every read is bounds-checked and every stack access
// checked, so damaged input ends in Error, never in undefined behaviour.

class Unpickler {
 public:
  // `persistent` turns a BINPERSID id into a value (storages).
  using PersistentLoad = std::function<ValuePtr(const ValuePtr&)>;

  Unpickler(const std::string& path, const uint8_t* data, size_t size, PersistentLoad persistent)
      : path_(path), data_(data), size_(size), persistent_(std::move(persistent)) {}

  size_t position() const { return pos_; }

  // Runs until STOP and returns the top of the stack.
  ValuePtr Load() {
    stack_.clear();
    marks_.clear();
    memo_.clear();
    while (true) {
      const size_t op_pos = pos_;
      const uint8_t op = U8();
      switch (op) {
        case 0x80: U8(); break;       // PROTO
        case 0x95: Bytes(8); break;   // FRAME: frames need no special handling in memory
        case '}': Push(Make(Kind::kDict)); break;
        case ']': Push(Make(Kind::kList)); break;
        case ')': Push(Make(Kind::kTuple)); break;
        case 0x8f: Push(Make(Kind::kList)); break;  // EMPTY_SET, modelled as a list
        case '(': marks_.push_back(stack_.size()); break;
        case 'N': Push(Make(Kind::kNone)); break;
        case 0x88: case 0x89: {  // NEWTRUE, NEWFALSE
          auto v = Make(Kind::kBool);
          v->b = op == 0x88;
          Push(v);
          break;
        }
        case 'J': Push(MakeInt(static_cast<int32_t>(Le(4)))); break;
        case 'K': Push(MakeInt(Le(1))); break;
        case 'M': Push(MakeInt(Le(2))); break;
        case 0x8a: Long(Le(1)); break;  // LONG1
        case 0x8b: Long(Le(4)); break;  // LONG4
        case 'G': {  // BINFLOAT, big-endian
          const uint8_t* p = Bytes(8);
          uint64_t bits = 0;
          for (int k = 0; k < 8; ++k) bits = (bits << 8) | p[k];
          auto v = Make(Kind::kFloat);
          std::memcpy(&v->f, &bits, 8);
          Push(v);
          break;
        }
        case 'X': Str(Kind::kStr, Le(4)); break;     // BINUNICODE
        case 0x8c: Str(Kind::kStr, Le(1)); break;    // SHORT_BINUNICODE
        case 0x8d: Str(Kind::kStr, Le(8)); break;    // BINUNICODE8
        case 'T': Str(Kind::kStr, Le(4)); break;     // BINSTRING (protocol 1)
        case 'U': Str(Kind::kStr, Le(1)); break;     // SHORT_BINSTRING
        case 'B': Str(Kind::kBytes, Le(4)); break;   // BINBYTES
        case 'C': Str(Kind::kBytes, Le(1)); break;   // SHORT_BINBYTES
        case 0x8e: Str(Kind::kBytes, Le(8)); break;  // BINBYTES8
        case 'q': memo_[Le(1)] = Top(); break;       // BINPUT
        case 'r': memo_[Le(4)] = Top(); break;       // LONG_BINPUT
        case 0x94: memo_[memo_.size()] = Top(); break;  // MEMOIZE
        case 'h': Push(Memo(Le(1))); break;          // BINGET
        case 'j': Push(Memo(Le(4))); break;          // LONG_BINGET
        case 'c': {  // GLOBAL "module\nname\n"
          std::string module = Line();
          std::string name = Line();
          Push(MakeStr(Kind::kGlobal, module + "." + name));
          break;
        }
        case 0x93: {  // STACK_GLOBAL
          ValuePtr name = Pop(), module = Pop();
          if (module->kind != Kind::kStr || name->kind != Kind::kStr) Fail("STACK_GLOBAL on non-strings");
          Push(MakeStr(Kind::kGlobal, module->s + "." + name->s));
          break;
        }
        case 't': {
          auto v = Make(Kind::kTuple);
          v->items = PopMark();
          Push(v);
          break;
        }
        case 0x85: case 0x86: case 0x87: {  // TUPLE1..3
          auto v = Make(Kind::kTuple);
          const int n = op - 0x84;
          v->items.resize(n);
          for (int k = n - 1; k >= 0; --k) v->items[k] = Pop();
          Push(v);
          break;
        }
        case 'a': {  // APPEND
          ValuePtr item = Pop();
          Append(Top(), {item});
          break;
        }
        case 'e': case 0x90: {  // APPENDS, ADDITEMS
          std::vector<ValuePtr> items = PopMark();
          Append(Top(), items);
          break;
        }
        case 's': {  // SETITEM
          ValuePtr value = Pop(), key = Pop();
          SetItems(Top(), {key, value});
          break;
        }
        case 'u': SetItems(Top(), PopMark()); break;  // SETITEMS then the target stays
        case 0x91: {  // FROZENSET
          auto v = Make(Kind::kList);
          v->items = PopMark();
          Push(v);
          break;
        }
        case 'R': {  // REDUCE
          ValuePtr args = Pop(), func = Pop();
          if (args->kind != Kind::kTuple) Fail("REDUCE with non-tuple arguments");
          Push(Reduce(func, args->items));
          break;
        }
        case 0x81: {  // NEWOBJ
          ValuePtr args = Pop(), cls = Pop();
          if (args->kind != Kind::kTuple) Fail("NEWOBJ with non-tuple arguments");
          Push(Reduce(cls, args->items));
          break;
        }
        case 0x92: {  // NEWOBJ_EX
          Pop();  // kwargs
          ValuePtr args = Pop(), cls = Pop();
          if (args->kind != Kind::kTuple) Fail("NEWOBJ_EX with non-tuple arguments");
          Push(Reduce(cls, args->items));
          break;
        }
        case 'b': {  // BUILD: only placeholder objects keep their state
          ValuePtr state = Pop();
          ValuePtr target = Top();
          if (target->kind == Kind::kObject) target->items.push_back(state);
          break;
        }
        case 'Q': {  // BINPERSID
          ValuePtr id = Pop();
          Push(persistent_(id));
          break;
        }
        case '0': Pop(); break;  // POP
        case '2': Push(Top()); break;  // DUP
        case '1': PopMark(); break;  // POP_MARK
        case '.': return Pop();  // STOP
        default: {
          std::ostringstream what;
          what << "unsupported pickle opcode " << Hex(&op, 1) << " at byte " << op_pos;
          Fail(what.str());
        }
      }
    }
  }

  [[noreturn]] void Fail(const std::string& what) const { ThrowInputError(path_, 0, what); }

 private:
  uint8_t U8() {
    if (pos_ >= size_) Fail("truncated pickle (ends at byte " + std::to_string(size_) + ")");
    return data_[pos_++];
  }

  const uint8_t* Bytes(uint64_t n) {
    if (n > size_ - pos_) Fail("truncated pickle (needs " + std::to_string(n) + " bytes at " +
                               std::to_string(pos_) + ", file has " + std::to_string(size_) + ")");
    const uint8_t* p = data_ + pos_;
    pos_ += n;
    return p;
  }

  uint64_t Le(int n) {
    const uint8_t* p = Bytes(n);
    uint64_t v = 0;
    for (int k = n - 1; k >= 0; --k) v = (v << 8) | p[k];
    return v;
  }

  void Long(uint64_t n) {
    const uint8_t* p = Bytes(n);
    if (n <= 8) {
      uint64_t v = 0;
      for (int k = static_cast<int>(n) - 1; k >= 0; --k) v = (v << 8) | p[k];
      if (n > 0 && n < 8 && (p[n - 1] & 0x80)) v |= ~uint64_t{0} << (8 * n);  // sign-extend
      Push(MakeInt(static_cast<int64_t>(v)));
    } else {
      Push(MakeStr(Kind::kBigInt, std::string(reinterpret_cast<const char*>(p), n)));
    }
  }

  void Str(Kind kind, uint64_t n) {
    const uint8_t* p = Bytes(n);
    Push(MakeStr(kind, std::string(reinterpret_cast<const char*>(p), n)));
  }

  std::string Line() {
    std::string out;
    while (true) {
      const char c = static_cast<char>(U8());
      if (c == '\n') return out;
      out += c;
      if (out.size() > 4096) Fail("GLOBAL name too long");
    }
  }

  void Push(ValuePtr v) { stack_.push_back(std::move(v)); }

  ValuePtr Pop() {
    if (stack_.empty() || (!marks_.empty() && stack_.size() <= marks_.back())) {
      Fail("pickle stack underflow at byte " + std::to_string(pos_));
    }
    ValuePtr v = std::move(stack_.back());
    stack_.pop_back();
    return v;
  }

  const ValuePtr& Top() {
    if (stack_.empty()) Fail("pickle stack underflow at byte " + std::to_string(pos_));
    return stack_.back();
  }

  std::vector<ValuePtr> PopMark() {
    if (marks_.empty()) Fail("pickle MARK missing at byte " + std::to_string(pos_));
    const size_t mark = marks_.back();
    marks_.pop_back();
    if (mark > stack_.size()) Fail("pickle stack underflow at byte " + std::to_string(pos_));
    std::vector<ValuePtr> items(std::make_move_iterator(stack_.begin() + mark),
                                std::make_move_iterator(stack_.end()));
    stack_.resize(mark);
    return items;
  }

  ValuePtr Memo(uint64_t index) {
    auto it = memo_.find(index);
    if (it == memo_.end()) Fail("pickle memo entry " + std::to_string(index) + " missing");
    return it->second;
  }

  void Append(const ValuePtr& target, const std::vector<ValuePtr>& items) {
    if (target->kind == Kind::kList || target->kind == Kind::kObject) {
      target->items.insert(target->items.end(), items.begin(), items.end());
    } else {
      Fail(std::string("APPEND to a ") + KindName(target->kind));
    }
  }

  void SetItems(const ValuePtr& target, const std::vector<ValuePtr>& kv) {
    if (kv.size() % 2 != 0) Fail("SETITEMS with an odd number of items");
    if (target->kind != Kind::kDict && target->kind != Kind::kObject) {
      Fail(std::string("SETITEM on a ") + KindName(target->kind));
    }
    for (size_t k = 0; k < kv.size(); k += 2) {
      bool replaced = false;
      // Replace equal string keys so the last assignment wins, as in Python.
      if (kv[k]->kind == Kind::kStr) {
        for (auto& e : target->entries) {
          if (e.first->kind == Kind::kStr && e.first->s == kv[k]->s) {
            e.second = kv[k + 1];
            replaced = true;
            break;
          }
        }
      }
      if (!replaced) target->entries.emplace_back(kv[k], kv[k + 1]);
    }
  }

  int64_t ArgInt(const std::vector<ValuePtr>& args, size_t k, const char* what) {
    if (k >= args.size() || args[k]->kind != Kind::kInt) Fail(std::string("bad ") + what);
    return args[k]->i;
  }

  std::vector<int64_t> ArgInts(const std::vector<ValuePtr>& args, size_t k, const char* what) {
    if (k >= args.size() || args[k]->kind != Kind::kTuple) Fail(std::string("bad ") + what);
    std::vector<int64_t> out;
    for (const auto& v : args[k]->items) {
      if (v->kind != Kind::kInt) Fail(std::string("bad ") + what);
      out.push_back(v->i);
    }
    return out;
  }

  // Calls the few functions a state_dict needs; everything else becomes a
  // placeholder object that the flattening step skips.
  ValuePtr Reduce(const ValuePtr& func, const std::vector<ValuePtr>& args) {
    const std::string name = func->kind == Kind::kGlobal ? func->s : "";
    if (name == "torch._utils._rebuild_tensor_v2" || name == "torch._utils._rebuild_tensor") {
      if (args.size() < 4 || args[0]->kind != Kind::kStorage) Fail("bad " + name + " arguments");
      auto t = Make(Kind::kTensor);
      t->storage = args[0];
      t->offset = ArgInt(args, 1, "tensor storage offset");
      t->sizes = ArgInts(args, 2, "tensor size");
      t->strides = ArgInts(args, 3, "tensor stride");
      if (t->sizes.size() != t->strides.size()) Fail("tensor size and stride differ in length");
      return t;
    }
    if (name == "torch._utils._rebuild_parameter" ||
        name == "torch._utils._rebuild_parameter_with_state") {
      if (args.empty() || args[0]->kind != Kind::kTensor) Fail("bad " + name + " arguments");
      return args[0];
    }
    if (name == "collections.OrderedDict" || name == "builtins.dict" ||
        name == "__builtin__.dict") {
      auto d = Make(Kind::kDict);
      // OrderedDict(iterable of pairs) as some writers emit it.
      if (!args.empty() && args[0]->kind == Kind::kList) {
        for (const auto& pair : args[0]->items) {
          if ((pair->kind == Kind::kTuple || pair->kind == Kind::kList) && pair->items.size() == 2) {
            SetItems(d, pair->items);
          }
        }
      }
      return d;
    }
    if (name == "builtins.set" || name == "__builtin__.set" || name == "builtins.frozenset") {
      auto l = Make(Kind::kList);
      if (!args.empty() && args[0]->kind == Kind::kList) l->items = args[0]->items;
      return l;
    }
    if (name == "torch.device" && !args.empty() && args[0]->kind == Kind::kStr) {
      return MakeStr(Kind::kStr, args[0]->s);  // the location only; tensors go to CPU anyway
    }
    if (name == "_codecs.encode" && !args.empty() && args[0]->kind == Kind::kStr) {
      return MakeStr(Kind::kBytes, args[0]->s);  // protocol-2 bytes, latin1 text
    }
    auto obj = Make(Kind::kObject);
    obj->type = func;
    obj->items = args;
    return obj;
  }

  std::string path_;
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  PersistentLoad persistent_;
  std::vector<ValuePtr> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint64_t, ValuePtr> memo_;
};

// ('storage', storage_type, key, location, numel[, view_metadata]) -> kStorage.
ValuePtr StorageFromId(const Unpickler& vm, const ValuePtr& id) {
  if (id->kind != Kind::kTuple || id->items.empty()) vm.Fail("persistent id is not a tuple");
  const auto& t = id->items;
  if (t[0]->kind == Kind::kStr && t[0]->s == "module") {
    return Make(Kind::kNone);  // source code of a pickled module class; not needed
  }
  if (t[0]->kind != Kind::kStr || t[0]->s != "storage" || t.size() < 5) {
    vm.Fail("unsupported persistent id (expected ('storage', ...))");
  }
  if (t[1]->kind != Kind::kGlobal) vm.Fail("storage type is not a class");
  auto s = Make(Kind::kStorage);
  if (!StorageDtype(t[1]->s, &s->dtype)) vm.Fail("unsupported storage type " + t[1]->s);
  if (t[2]->kind == Kind::kStr) {
    s->s = t[2]->s;
  } else if (t[2]->kind == Kind::kInt) {
    s->s = std::to_string(t[2]->i);
  } else {
    vm.Fail("storage key is not a string");
  }
  if (t[4]->kind != Kind::kInt || t[4]->i < 0) vm.Fail("bad storage size");
  s->numel = t[4]->i;
  // Legacy storage views (torch < 0.4): (view_key, offset, size) into a root.
  if (t.size() >= 6 && t[5]->kind == Kind::kTuple) {
    const auto& view = t[5]->items;
    if (view.size() != 3 || view[0]->kind != Kind::kStr || view[1]->kind != Kind::kInt ||
        view[2]->kind != Kind::kInt) {
      vm.Fail("bad storage view metadata");
    }
    s->view_of = s->s;
    s->s = view[0]->s;
    s->view_offset = view[1]->i;
    s->numel = view[2]->i;
  }
  return s;
}

// Storage bytes by key, filled by the format-specific readers.
using StorageMap = std::unordered_map<std::string, torch::Tensor>;

torch::Tensor MakeStorage(const std::string& path, const uint8_t* p, uint64_t nbytes,
                          torch::ScalarType dtype, const std::string& key) {
  const int64_t elem = static_cast<int64_t>(c10::elementSize(dtype));
  if (nbytes % elem != 0) {
    ThrowInputError(path, 0, "storage " + key + " has " + std::to_string(nbytes) +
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
  int64_t last = t.offset;
  bool empty = false;
  for (size_t d = 0; d < t.sizes.size(); ++d) {
    if (t.sizes[d] < 0 || t.strides[d] < 0 || t.sizes[d] > (int64_t{1} << 40) ||
        t.strides[d] > (int64_t{1} << 40)) {
      ThrowInputError(path, 0, "tensor " + name + " has a bad size or stride");
    }
    if (t.sizes[d] == 0) empty = true;
    else last += (t.sizes[d] - 1) * t.strides[d];
  }
  if (t.offset < 0 || (!empty && last >= flat.numel())) {
    ThrowInputError(path, 0, "tensor " + name + " reaches past its storage (" +
                                 std::to_string(last + 1) + " > " + std::to_string(flat.numel()) +
                                 " elements)");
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
    if (k->kind == Kind::kStr) key = k->s;
    else if (k->kind == Kind::kInt) key = std::to_string(k->i);
    else continue;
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
    ThrowInputError(path, 0, "holds a pickled Python object of class " + cls +
                                 " (a whole model?), not a state_dict");
  }
  if (root->kind == Kind::kTensor) {
    return {{"", Materialize(path, "", *root, storages)}};
  }
  if (root->kind != Kind::kDict) {
    ThrowInputError(path, 0, std::string("top-level object is a ") + KindName(root->kind) +
                                 ", not a state_dict");
  }
  StateDict out;
  Flatten(path, root, "", 0, storages, &out);
  return out;
}

// ---------------------------------------------------------------------------
// Zip format (torch >= 1.6): stored entries "<archive>/data.pkl" and
// "<archive>/data/<key>", with zip64 end records.

struct ZipEntry {
  uint64_t offset = 0;  // of the data
  uint64_t size = 0;
};

uint64_t ReadLe(const uint8_t* p, int n) {
  uint64_t v = 0;
  for (int k = n - 1; k >= 0; --k) v = (v << 8) | p[k];
  return v;
}

std::unordered_map<std::string, ZipEntry> ReadZipDirectory(const std::string& path,
                                                           const std::vector<uint8_t>& buf) {
  auto fail = [&](const std::string& what) { ThrowInputError(path, 0, what); };
  const size_t n = buf.size();
  if (n < 22) fail("truncated zip: central directory missing");
  // End of central directory: at the end, before a comment of up to 64 KiB.
  size_t eocd = std::string::npos;
  const size_t lowest = n > 22 + 65535 ? n - 22 - 65535 : 0;
  for (size_t p = n - 22 + 1; p-- > lowest;) {
    if (ReadLe(&buf[p], 4) == 0x06054b50) {
      eocd = p;
      break;
    }
  }
  if (eocd == std::string::npos) fail("truncated zip: central directory missing");
  uint64_t count = ReadLe(&buf[eocd + 10], 2);
  uint64_t cd_size = ReadLe(&buf[eocd + 12], 4);
  uint64_t cd_offset = ReadLe(&buf[eocd + 16], 4);
  if (eocd >= 20 && ReadLe(&buf[eocd - 20], 4) == 0x07064b50) {
    const uint64_t z64 = ReadLe(&buf[eocd - 20 + 8], 8);
    if (z64 > n || n - z64 < 56 || ReadLe(&buf[z64], 4) != 0x06064b50) {
      fail("corrupt zip: bad zip64 end record");
    }
    count = ReadLe(&buf[z64 + 32], 8);
    cd_size = ReadLe(&buf[z64 + 40], 8);
    cd_offset = ReadLe(&buf[z64 + 48], 8);
  }
  if (cd_offset > n || cd_size > n - cd_offset) fail("truncated zip: central directory missing");
  std::unordered_map<std::string, ZipEntry> entries;
  size_t p = cd_offset;
  const size_t end = cd_offset + cd_size;
  for (uint64_t e = 0; e < count; ++e) {
    if (p > end || end - p < 46 || ReadLe(&buf[p], 4) != 0x02014b50) {
      fail("corrupt zip: bad central directory entry " + std::to_string(e));
    }
    const uint64_t method = ReadLe(&buf[p + 10], 2);
    uint64_t comp_size = ReadLe(&buf[p + 20], 4);
    uint64_t size = ReadLe(&buf[p + 24], 4);
    const size_t name_len = ReadLe(&buf[p + 28], 2);
    const size_t extra_len = ReadLe(&buf[p + 30], 2);
    const size_t comment_len = ReadLe(&buf[p + 32], 2);
    uint64_t local = ReadLe(&buf[p + 42], 4);
    if (end - p - 46 < name_len + extra_len + comment_len) fail("corrupt zip: entry overruns");
    std::string name(reinterpret_cast<const char*>(&buf[p + 46]), name_len);
    // Zip64 extra field: the 64-bit values of the fields saturated above.
    for (size_t x = p + 46 + name_len; x + 4 <= p + 46 + name_len + extra_len;) {
      const uint64_t id = ReadLe(&buf[x], 2), len = ReadLe(&buf[x + 2], 2);
      if (x + 4 + len > p + 46 + name_len + extra_len) break;
      if (id == 1) {
        size_t q = x + 4;
        auto take = [&](uint64_t* field) {
          if (*field == 0xFFFFFFFF && q + 8 <= x + 4 + len) {
            *field = ReadLe(&buf[q], 8);
            q += 8;
          }
        };
        take(&size);
        take(&comp_size);
        take(&local);
      }
      x += 4 + len;
    }
    if (method != 0) {
      fail("zip entry " + name + " is compressed (method " + std::to_string(method) +
           "); torch.save writes stored entries only");
    }
    if (local > n || n - local < 30 || ReadLe(&buf[local], 4) != 0x04034b50) {
      fail("corrupt zip: bad local header of " + name);
    }
    const uint64_t data = local + 30 + ReadLe(&buf[local + 26], 2) + ReadLe(&buf[local + 28], 2);
    if (data > n || size > n - data) fail("truncated zip: entry " + name + " cut off");
    entries[name] = {data, size};
    p += 46 + name_len + extra_len + comment_len;
  }
  return entries;
}

StateDict ReadZip(const std::string& path, const std::vector<uint8_t>& buf) {
  const auto entries = ReadZipDirectory(path, buf);
  std::string prefix;
  bool found = false;
  for (const auto& [name, e] : entries) {
    const std::string tail = "data.pkl";
    if (name.size() >= tail.size() && name.compare(name.size() - tail.size(), tail.size(), tail) == 0 &&
        (!found || name.size() < prefix.size() + tail.size())) {
      prefix = name.substr(0, name.size() - tail.size());
      found = true;
    }
  }
  if (!found) ThrowInputError(path, 0, "zip file without data.pkl: not a PyTorch checkpoint");
  auto bo = entries.find(prefix + "byteorder");
  if (bo != entries.end()) {
    const std::string order(reinterpret_cast<const char*>(&buf[bo->second.offset]), bo->second.size);
    if (order != "little") ThrowInputError(path, 0, "unsupported byte order " + order);
  }
  const ZipEntry pkl = entries.at(prefix + "data.pkl");
  StorageMap storages;
  Unpickler* vm_ptr = nullptr;
  Unpickler vm(path, buf.data() + pkl.offset, pkl.size, [&](const ValuePtr& id) {
    ValuePtr s = StorageFromId(*vm_ptr, id);
    if (s->kind != Kind::kStorage || storages.count(s->s)) return s;
    auto it = entries.find(prefix + "data/" + s->s);
    if (it == entries.end()) ThrowInputError(path, 0, "storage data/" + s->s + " missing");
    const int64_t elem = static_cast<int64_t>(c10::elementSize(s->dtype));
    if (static_cast<uint64_t>(s->numel) > it->second.size / elem) {
      ThrowInputError(path, 0, "storage data/" + s->s + " is shorter than its " +
                                   std::to_string(s->numel) + " elements");
    }
    storages[s->s] = MakeStorage(path, buf.data() + it->second.offset, s->numel * elem, s->dtype, s->s);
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
  auto run = [&](Unpickler::PersistentLoad load) {
    Unpickler vm(path, data + pos, buf.size() - pos, std::move(load));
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
    ThrowInputError(path, 0, "unsupported legacy protocol version " +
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
    const uint64_t numel = ReadLe(data + pos, 8);
    pos += 8;
    const uint64_t elem = c10::elementSize(ref.dtype);
    if (numel > (buf.size() - pos) / elem) {
      ThrowInputError(path, 0, "truncated: storage " + k->s + " needs " +
                                   std::to_string(numel * elem) + " bytes, " +
                                   std::to_string(buf.size() - pos) + " left");
    }
    if (ref.view_of.empty() && static_cast<uint64_t>(ref.numel) != numel) {
      ThrowInputError(path, 0, "storage " + k->s + " holds " + std::to_string(numel) +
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
  std::vector<uint8_t> buf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (buf.size() < 4) ThrowInputError(path, 0, "file too short for a PyTorch checkpoint");
  if (ReadLe(buf.data(), 4) == 0x04034b50) return ReadZip(path, buf);
  if (buf[0] == 0x80 && buf[1] >= 2 && buf[1] <= 5) return ReadLegacy(path, buf);
  if (buf.size() > 262 && std::memcmp(&buf[257], "ustar", 5) == 0) {
    ThrowInputError(path, 0, "tar checkpoint of torch < 0.4: unsupported, re-save it");
  }
  ThrowInputError(path, 0, "not a PyTorch checkpoint (magic " + Hex(buf.data(), 4) + ")");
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
