#pragma once
// A configuration choice is an enum with one table of its names: the loader parses by it, the
// generated docs list it, and logs and errors print by it, so a name is written once.
//
// An enum takes part by declaring, next to itself, `constexpr auto enumNames(E)` returning its
// table (found by argument-dependent lookup); `name(e)` and `parseName<E>(text)` then work for it.
#include <array>
#include <optional>
#include <string>
#include <string_view>

namespace picker {

template <class E>
struct EnumName {
  E value;
  const char* name;
};

template <class E>
concept NamedEnum = requires(E e) { enumNames(e); };

template <NamedEnum E>
const char* name(E value) {
  for (const auto& n : enumNames(value))
    if (n.value == value) return n.name;
  return "?";
}

template <NamedEnum E>
std::optional<E> parseName(std::string_view text) {
  for (const auto& n : enumNames(E{}))
    if (text == n.name) return n.value;
  return std::nullopt;
}

// "a, b or c": what a choice allows, for errors and help.
template <NamedEnum E>
std::string allowedNames() {
  std::string s;
  const auto names = enumNames(E{});
  for (size_t i = 0; i < names.size(); ++i) {
    if (i) s += i + 1 == names.size() ? " or " : ", ";
    s += names[i].name;
  }
  return s;
}

}  // namespace picker
