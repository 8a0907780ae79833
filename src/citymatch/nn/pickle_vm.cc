#include "citymatch/nn/pickle_vm.h"

#include <cstring>
#include <sstream>

#include "citymatch/core/error.h"

namespace citymatch {
namespace pickle {
namespace {

// Storage class names as torch.save writes them, with their element types.
// CUDA storage classes of old legacy files map to the same CPU types.
bool StorageDtype(std::string name, torch::ScalarType* dtype) {
  const std::string cuda = "torch.cuda.";
  if (name.compare(0, cuda.size(), cuda) == 0) name = "torch." + name.substr(cuda.size());
  static const std::unordered_map<std::string, torch::ScalarType> kTypes = {
      {"torch.FloatStorage", torch::kFloat}, {"torch.DoubleStorage", torch::kDouble},
      {"torch.HalfStorage", torch::kHalf},   {"torch.BFloat16Storage", torch::kBFloat16},
      {"torch.LongStorage", torch::kLong},   {"torch.IntStorage", torch::kInt},
      {"torch.ShortStorage", torch::kShort}, {"torch.CharStorage", torch::kChar},
      {"torch.ByteStorage", torch::kByte},   {"torch.BoolStorage", torch::kBool},
  };
  auto it = kTypes.find(name);
  if (it == kTypes.end()) return false;
  *dtype = it->second;
  return true;
}

}  // namespace

Value::~Value() {
  std::vector<ValuePtr> pending;
  auto take = [&pending](Value& v) {
    for (ValuePtr& item : v.items) pending.push_back(std::move(item));
    for (auto& [key, value] : v.entries) {
      pending.push_back(std::move(key));
      pending.push_back(std::move(value));
    }
    pending.push_back(std::move(v.type));
    pending.push_back(std::move(v.storage));
    v.items.clear();
    v.entries.clear();
  };
  take(*this);
  while (!pending.empty()) {
    ValuePtr v = std::move(pending.back());
    pending.pop_back();
    // The last owner empties a value before it dies, so its destructor finds
    // nothing to recurse into. Values never cross threads.
    if (v && v.use_count() == 1) take(*v);
  }
}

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
    case Kind::kNone:
      return "None";
    case Kind::kBool:
      return "bool";
    case Kind::kInt:
      return "int";
    case Kind::kBigInt:
      return "int";
    case Kind::kFloat:
      return "float";
    case Kind::kStr:
      return "str";
    case Kind::kBytes:
      return "bytes";
    case Kind::kList:
      return "list";
    case Kind::kTuple:
      return "tuple";
    case Kind::kDict:
      return "dict";
    case Kind::kGlobal:
      return "class";
    case Kind::kObject:
      return "object";
    case Kind::kStorage:
      return "storage";
    case Kind::kTensor:
      return "tensor";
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

Unpickler::~Unpickler() {
  // Hold every value still alive, then empty them all: nothing is freed
  // while emptying, so neither a cycle nor a deep nesting recurses.
  std::vector<ValuePtr> alive;
  for (const std::weak_ptr<Value>& w : made_) {
    if (ValuePtr v = w.lock()) alive.push_back(std::move(v));
  }
  for (const ValuePtr& v : alive) {
    v->items.clear();
    v->entries.clear();
    v->type.reset();
    v->storage.reset();
  }
}

ValuePtr Unpickler::Load() {
  stack_.clear();
  marks_.clear();
  memo_.clear();
  while (true) {
    const size_t op_pos = pos_;
    const uint8_t op = U8();
    switch (op) {
      case 0x80:  // PROTO
        U8();
        break;
      case 0x95:  // FRAME: frames need no special handling in memory
        Bytes(8);
        break;
      case '}':
        Push(Make(Kind::kDict));
        break;
      case ']':
        Push(Make(Kind::kList));
        break;
      case ')':
        Push(Make(Kind::kTuple));
        break;
      case 0x8f:  // EMPTY_SET, modelled as a list
        Push(Make(Kind::kList));
        break;
      case '(':
        marks_.push_back(stack_.size());
        break;
      case 'N':
        Push(Make(Kind::kNone));
        break;
      case 0x88:  // NEWTRUE
      case 0x89:  // NEWFALSE
        PushBool(op == 0x88);
        break;
      case 'J':
        Push(MakeInt(static_cast<int32_t>(Le(4))));
        break;
      case 'K':
        Push(MakeInt(Le(1)));
        break;
      case 'M':
        Push(MakeInt(Le(2)));
        break;
      case 0x8a:  // LONG1
        Long(Le(1));
        break;
      case 0x8b:  // LONG4
        Long(Le(4));
        break;
      case 'G':  // BINFLOAT
        BinFloat();
        break;
      case 'X':  // BINUNICODE
        Str(Kind::kStr, Le(4));
        break;
      case 0x8c:  // SHORT_BINUNICODE
        Str(Kind::kStr, Le(1));
        break;
      case 0x8d:  // BINUNICODE8
        Str(Kind::kStr, Le(8));
        break;
      case 'T':  // BINSTRING (protocol 1)
        Str(Kind::kStr, Le(4));
        break;
      case 'U':  // SHORT_BINSTRING
        Str(Kind::kStr, Le(1));
        break;
      case 'B':  // BINBYTES
        Str(Kind::kBytes, Le(4));
        break;
      case 'C':  // SHORT_BINBYTES
        Str(Kind::kBytes, Le(1));
        break;
      case 0x8e:  // BINBYTES8
        Str(Kind::kBytes, Le(8));
        break;
      case 'q':  // BINPUT
        memo_[Le(1)] = Top();
        break;
      case 'r':  // LONG_BINPUT
        memo_[Le(4)] = Top();
        break;
      case 0x94:  // MEMOIZE
        memo_[memo_.size()] = Top();
        break;
      case 'h':  // BINGET
        Push(Memo(Le(1)));
        break;
      case 'j':  // LONG_BINGET
        Push(Memo(Le(4)));
        break;
      case 'c':  // GLOBAL
        Global();
        break;
      case 0x93:  // STACK_GLOBAL
        StackGlobal();
        break;
      case 't':  // TUPLE
        PushMarked(Kind::kTuple);
        break;
      case 0x85:  // TUPLE1
      case 0x86:  // TUPLE2
      case 0x87:  // TUPLE3
        SmallTuple(op - 0x84);
        break;
      case 'a':  // APPEND
        AppendOne();
        break;
      case 'e':   // APPENDS
      case 0x90:  // ADDITEMS
        AppendMarked();
        break;
      case 's':  // SETITEM
        SetItem();
        break;
      case 'u':  // SETITEMS
        SetMarked();
        break;
      case 0x91:  // FROZENSET
        PushMarked(Kind::kList);
        break;
      case 'R':  // REDUCE
        Call("REDUCE");
        break;
      case 0x81:  // NEWOBJ
        Call("NEWOBJ");
        break;
      case 0x92:  // NEWOBJ_EX
        Pop();    // kwargs
        Call("NEWOBJ_EX");
        break;
      case 'b':  // BUILD
        Build();
        break;
      case 'Q':  // BINPERSID
        PersistentId();
        break;
      case '0':  // POP
        Pop();
        break;
      case '2':  // DUP
        Push(Top());
        break;
      case '1':  // POP_MARK
        PopMark();
        break;
      case '.':  // STOP
        return Pop();
      default:
        UnsupportedOpcode(op, op_pos);
    }
  }
}

void Unpickler::Fail(const std::string& what) const { ThrowInputError(path_, 0, what); }

uint8_t Unpickler::U8() {
  if (pos_ >= size_) Fail("truncated pickle (ends at byte " + std::to_string(size_) + ")");
  return data_[pos_++];
}

const uint8_t* Unpickler::Bytes(uint64_t n) {
  if (n > size_ - pos_)
    Fail("truncated pickle (needs " + std::to_string(n) + " bytes at " + std::to_string(pos_) +
         ", file has " + std::to_string(size_) + ")");
  const uint8_t* p = data_ + pos_;
  pos_ += n;
  return p;
}

uint64_t Unpickler::Le(int n) {
  const uint8_t* p = Bytes(n);
  uint64_t v = 0;
  for (int k = n - 1; k >= 0; --k) v = (v << 8) | p[k];
  return v;
}

void Unpickler::Long(uint64_t n) {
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

void Unpickler::Str(Kind kind, uint64_t n) {
  const uint8_t* p = Bytes(n);
  Push(MakeStr(kind, std::string(reinterpret_cast<const char*>(p), n)));
}

std::string Unpickler::Line() {
  std::string out;
  while (true) {
    const char c = static_cast<char>(U8());
    if (c == '\n') return out;
    out += c;
    if (out.size() > 4096) Fail("GLOBAL name too long");
  }
}

void Unpickler::PushBool(bool b) {
  auto v = Make(Kind::kBool);
  v->b = b;
  Push(v);
}

void Unpickler::BinFloat() {  // big-endian
  const uint8_t* p = Bytes(8);
  uint64_t bits = 0;
  for (int k = 0; k < 8; ++k) bits = (bits << 8) | p[k];
  auto v = Make(Kind::kFloat);
  std::memcpy(&v->f, &bits, 8);
  Push(v);
}

void Unpickler::Global() {  // "module\nname\n"
  std::string module = Line();
  std::string name = Line();
  Push(MakeStr(Kind::kGlobal, module + "." + name));
}

void Unpickler::StackGlobal() {
  ValuePtr name = Pop(), module = Pop();
  if (module->kind != Kind::kStr || name->kind != Kind::kStr) Fail("STACK_GLOBAL on non-strings");
  Push(MakeStr(Kind::kGlobal, module->s + "." + name->s));
}

void Unpickler::SmallTuple(int n) {
  auto v = Make(Kind::kTuple);
  v->items.resize(n);
  for (int k = n - 1; k >= 0; --k) v->items[k] = Pop();
  Push(v);
}

void Unpickler::PushMarked(Kind kind) {
  auto v = Make(kind);
  v->items = PopMark();
  Push(v);
}

void Unpickler::AppendOne() {
  ValuePtr item = Pop();
  Append(Top(), {item});
}

// The items are popped before the target is looked up: it lies below them.
void Unpickler::AppendMarked() {
  std::vector<ValuePtr> items = PopMark();
  Append(Top(), items);
}

void Unpickler::SetItem() {
  ValuePtr value = Pop(), key = Pop();
  SetItems(Top(), {key, value});
}

// The target stays on the stack.
void Unpickler::SetMarked() {
  std::vector<ValuePtr> kv = PopMark();
  SetItems(Top(), kv);
}

// REDUCE, NEWOBJ and NEWOBJ_EX (its kwargs popped): callable, argument tuple.
void Unpickler::Call(const std::string& opcode) {
  ValuePtr args = Pop(), func = Pop();
  if (args->kind != Kind::kTuple) Fail(opcode + " with non-tuple arguments");
  Push(Reduce(func, args->items));
}

// Only placeholder objects keep their state.
void Unpickler::Build() {
  ValuePtr state = Pop();
  ValuePtr target = Top();
  if (target->kind == Kind::kObject) target->items.push_back(state);
}

void Unpickler::PersistentId() {
  ValuePtr id = Pop();
  Push(persistent_(id));
}

void Unpickler::UnsupportedOpcode(uint8_t op, size_t op_pos) const {
  std::ostringstream what;
  what << "unsupported pickle opcode " << Hex(&op, 1) << " at byte " << op_pos;
  Fail(what.str());
}

ValuePtr Unpickler::Pop() {
  if (stack_.empty() || (!marks_.empty() && stack_.size() <= marks_.back())) {
    Fail("pickle stack underflow at byte " + std::to_string(pos_));
  }
  ValuePtr v = std::move(stack_.back());
  stack_.pop_back();
  return v;
}

const ValuePtr& Unpickler::Top() {
  if (stack_.empty()) Fail("pickle stack underflow at byte " + std::to_string(pos_));
  return stack_.back();
}

std::vector<ValuePtr> Unpickler::PopMark() {
  if (marks_.empty()) Fail("pickle MARK missing at byte " + std::to_string(pos_));
  const size_t mark = marks_.back();
  marks_.pop_back();
  if (mark > stack_.size()) Fail("pickle stack underflow at byte " + std::to_string(pos_));
  std::vector<ValuePtr> items(std::make_move_iterator(stack_.begin() + mark),
                              std::make_move_iterator(stack_.end()));
  stack_.resize(mark);
  return items;
}

ValuePtr Unpickler::Memo(uint64_t index) {
  auto it = memo_.find(index);
  if (it == memo_.end()) Fail("pickle memo entry " + std::to_string(index) + " missing");
  return it->second;
}

void Unpickler::Append(const ValuePtr& target, const std::vector<ValuePtr>& items) {
  if (target->kind == Kind::kList || target->kind == Kind::kObject) {
    target->items.insert(target->items.end(), items.begin(), items.end());
  } else {
    Fail(std::string("APPEND to a ") + KindName(target->kind));
  }
}

void Unpickler::SetItems(const ValuePtr& target, const std::vector<ValuePtr>& kv) {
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

int64_t Unpickler::ArgInt(const std::vector<ValuePtr>& args, size_t k, const char* what) {
  if (k >= args.size() || args[k]->kind != Kind::kInt) Fail(std::string("bad ") + what);
  return args[k]->i;
}

std::vector<int64_t> Unpickler::ArgInts(const std::vector<ValuePtr>& args, size_t k,
                                        const char* what) {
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
ValuePtr Unpickler::Reduce(const ValuePtr& func, const std::vector<ValuePtr>& args) {
  const std::string name = func->kind == Kind::kGlobal ? func->s : "";
  if (name == "torch._utils._rebuild_tensor_v2" || name == "torch._utils._rebuild_tensor") {
    return RebuildTensor(name, args);
  }
  if (name == "torch._utils._rebuild_parameter" ||
      name == "torch._utils._rebuild_parameter_with_state") {
    if (args.empty() || args[0]->kind != Kind::kTensor) Fail("bad " + name + " arguments");
    return args[0];
  }
  if (name == "collections.OrderedDict" || name == "builtins.dict" || name == "__builtin__.dict") {
    return NewDict(args);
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

// _rebuild_tensor[_v2](storage, storage_offset, size, stride, ...).
ValuePtr Unpickler::RebuildTensor(const std::string& name, const std::vector<ValuePtr>& args) {
  if (args.size() < 4 || args[0]->kind != Kind::kStorage) Fail("bad " + name + " arguments");
  auto t = Make(Kind::kTensor);
  t->storage = args[0];
  t->offset = ArgInt(args, 1, "tensor storage offset");
  t->sizes = ArgInts(args, 2, "tensor size");
  t->strides = ArgInts(args, 3, "tensor stride");
  if (t->sizes.size() != t->strides.size()) Fail("tensor size and stride differ in length");
  return t;
}

ValuePtr Unpickler::NewDict(const std::vector<ValuePtr>& args) {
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

}  // namespace pickle
}  // namespace citymatch
