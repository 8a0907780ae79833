#pragma once

// The pickle virtual machine under ReadCheckpoint, internal to nn/: enough of
// Python's pickle protocols 1-5 for what torch.save writes, with torch's
// tensor rebuild functions and storage persistent ids modelled. Every read is
// bounds-checked and every stack access checked, so damaged input ends in
// Error, never in undefined behaviour.

#include <torch/torch.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace citymatch {
namespace pickle {

// Object model of the machine. One tagged struct keeps the machine small;
// checkpoints hold a few thousand objects, so its size does not matter.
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
  Value() = default;
  Value(const Value&) = delete;
  Value& operator=(const Value&) = delete;
  // Releases nested values iteratively: a pickle of a few bytes per level
  // can nest a million tuples, which recursive destruction would turn into
  // a stack overflow.
  ~Value();

  Kind kind = Kind::kNone;
  bool b = false;
  int64_t i = 0;
  double f = 0.0;
  std::string s;                // str, bytes, big int bytes, global "module.name", storage key
  std::vector<ValuePtr> items;  // list, tuple, object args
  std::vector<std::pair<ValuePtr, ValuePtr>> entries;  // dict (insertion order)
  ValuePtr type;                                       // object class
  // Storage reference (kStorage) and tensor metadata (kTensor).
  torch::ScalarType dtype = torch::kFloat;
  int64_t numel = 0;
  std::string view_of;  // legacy storage views: the root storage key
  int64_t view_offset = 0;
  ValuePtr storage;  // kTensor: its kStorage
  int64_t offset = 0;
  std::vector<int64_t> sizes, strides;
};

ValuePtr Make(Kind kind);
ValuePtr MakeInt(int64_t i);
ValuePtr MakeStr(Kind kind, std::string s);

// The Python type name, for errors.
const char* KindName(Kind kind);

// "0x" and the bytes in hex, for errors naming magic numbers and opcodes.
std::string Hex(const uint8_t* p, size_t n);

class Unpickler {
 public:
  // `persistent` turns a BINPERSID id into a value (storages).
  using PersistentLoad = std::function<ValuePtr(const ValuePtr&)>;

  Unpickler(const std::string& path, const uint8_t* data, size_t size, PersistentLoad persistent)
      : path_(path), data_(data), size_(size), persistent_(std::move(persistent)) {}
  // A damaged pickle can make values contain each other (a list appended to
  // itself through the memo or DUP), which shared_ptr never frees: the
  // machine empties the containers of every value it made when it is
  // destroyed, so it must outlive the use of what Load returned.
  ~Unpickler();
  Unpickler(const Unpickler&) = delete;
  Unpickler& operator=(const Unpickler&) = delete;

  size_t position() const { return pos_; }

  // Runs until STOP and returns the top of the stack.
  ValuePtr Load();

  [[noreturn]] void Fail(const std::string& what) const;

 private:
  // Reading the opcode stream.
  uint8_t U8();
  const uint8_t* Bytes(uint64_t n);
  uint64_t Le(int n);
  std::string Line();

  // Opcode bodies beyond a push or a pop.
  void Long(uint64_t n);
  void Str(Kind kind, uint64_t n);
  void PushBool(bool b);
  void BinFloat();
  void Global();
  void StackGlobal();
  void SmallTuple(int n);
  void PushMarked(Kind kind);
  void AppendOne();
  void AppendMarked();
  void SetItem();
  void SetMarked();
  void Call(const std::string& opcode);
  void Build();
  void PersistentId();
  [[noreturn]] void UnsupportedOpcode(uint8_t op, size_t op_pos) const;

  // The stack, the marks and the memo.
  void Push(ValuePtr v) {
    made_.push_back(v);
    stack_.push_back(std::move(v));
  }
  ValuePtr Pop();
  const ValuePtr& Top();
  std::vector<ValuePtr> PopMark();
  ValuePtr Memo(uint64_t index);
  void Append(const ValuePtr& target, const std::vector<ValuePtr>& items);
  void SetItems(const ValuePtr& target, const std::vector<ValuePtr>& kv);

  // Calls of the few functions a state_dict needs.
  int64_t ArgInt(const std::vector<ValuePtr>& args, size_t k, const char* what);
  std::vector<int64_t> ArgInts(const std::vector<ValuePtr>& args, size_t k, const char* what);
  ValuePtr Reduce(const ValuePtr& func, const std::vector<ValuePtr>& args);
  ValuePtr RebuildTensor(const std::string& name, const std::vector<ValuePtr>& args);
  ValuePtr NewDict(const std::vector<ValuePtr>& args);

  std::string path_;
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  PersistentLoad persistent_;
  std::vector<ValuePtr> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint64_t, ValuePtr> memo_;
  std::vector<std::weak_ptr<Value>> made_;  // every value pushed, for ~Unpickler
};

// A torch storage persistent id, ('storage', storage_type, key, location,
// numel[, view_metadata]), as a kStorage value; ('module', ...) as None.
// Errors go through `vm`, which names the file.
ValuePtr StorageFromId(const Unpickler& vm, const ValuePtr& id);

}  // namespace pickle
}  // namespace citymatch
