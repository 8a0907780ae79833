#include "citymatch/citygml/crs.h"

#include <proj.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <regex>

#include "citymatch/core/error.h"
#include "citymatch/core/log.h"

namespace citymatch {
namespace {

std::string Trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

// PROJ contexts are not thread safe; one per object keeps CrsTransform
// usable from several threads as long as each thread has its own.
struct Context {
  PJ_CONTEXT* ctx = nullptr;
  Context() {
    ctx = proj_context_create();
    proj_log_level(ctx, PJ_LOG_NONE);  // errors are reported through Error
  }
  ~Context() { proj_context_destroy(ctx); }
};

// Whether the horizontal part of `crs` lists northing/latitude first.
bool NorthFirst(PJ_CONTEXT* ctx, PJ* crs) {
  PJ* horizontal = nullptr;
  if (proj_get_type(crs) == PJ_TYPE_COMPOUND_CRS) {
    horizontal = proj_crs_get_sub_crs(ctx, crs, 0);
  } else {
    horizontal = proj_clone(ctx, crs);
  }
  if (horizontal == nullptr) return false;
  bool north = false;
  PJ* cs = proj_crs_get_coordinate_system(ctx, horizontal);
  if (cs != nullptr) {
    const char* direction = nullptr;
    if (proj_cs_get_axis_info(ctx, cs, 0, nullptr, nullptr, &direction, nullptr, nullptr, nullptr,
                              nullptr) &&
        direction != nullptr) {
      std::string d = direction;
      std::transform(d.begin(), d.end(), d.begin(), ::tolower);
      north = d == "north" || d == "south";
    }
    proj_destroy(cs);
  }
  proj_destroy(horizontal);
  return north;
}

}  // namespace

std::string NormalizeCrsName(const std::string& srs_name) {
  const std::string s = Trim(srs_name);
  if (s.empty()) return s;
  std::smatch m;
  // Compound URN: urn:ogc:def:crs,crs:EPSG::25832,crs:EPSG::7837
  static const std::regex kCompound(
      R"(urn:ogc:def:crs,crs:EPSG:[0-9.]*:([0-9]+),crs:EPSG:[0-9.]*:([0-9]+))", std::regex::icase);
  if (std::regex_search(s, m, kCompound)) return "EPSG:" + m[1].str() + "+" + m[2].str();
  static const std::regex kUrn(R"(^urn:(x-)?ogc:def:crs:EPSG:[0-9.]*:([0-9]+)$)",
                               std::regex::icase);
  if (std::regex_match(s, m, kUrn)) return "EPSG:" + m[2].str();
  static const std::regex kUrl(R"(^https?://www\.opengis\.net/def/crs/EPSG/[0-9.]+/([0-9]+)$)",
                               std::regex::icase);
  if (std::regex_match(s, m, kUrl)) return "EPSG:" + m[1].str();
  static const std::regex kEpsg(R"(^EPSG:+([0-9]+)(\+[0-9]+)?$)", std::regex::icase);
  if (std::regex_match(s, m, kEpsg)) return "EPSG:" + m[1].str() + m[2].str();
  return s;
}

bool IsKnownCrs(const std::string& crs) {
  if (crs.empty()) return false;
  Context c;
  PJ* pj = proj_create(c.ctx, crs.c_str());
  if (pj == nullptr) return false;
  const bool is_crs = proj_is_crs(pj);
  proj_destroy(pj);
  return is_crs;
}

struct CrsTransform::Impl {
  Context context;
  PJ* transform = nullptr;
  bool swap_output = false;
  double height_offset = 0.0;
  std::string description;
};

CrsTransform::CrsTransform(const std::string& source_crs, const std::string& target_crs,
                           double height_offset)
    : impl_(new Impl) {
  impl_->height_offset = height_offset;
  impl_->description = source_crs + " -> " + target_crs;
  PJ_CONTEXT* ctx = impl_->context.ctx;
  PJ* target = proj_create(ctx, target_crs.c_str());
  if (target == nullptr || !proj_is_crs(target)) {
    if (target != nullptr) proj_destroy(target);
    ThrowError("unknown target CRS '" + target_crs + "'");
  }
  impl_->swap_output = NorthFirst(ctx, target);
  proj_destroy(target);
  impl_->transform = proj_create_crs_to_crs(ctx, source_crs.c_str(), target_crs.c_str(), nullptr);
  if (impl_->transform == nullptr) {
    const int err = proj_context_errno(ctx);
    ThrowError("no coordinate transformation " + impl_->description + " (" +
               proj_context_errno_string(ctx, err) + ")");
  }
}

CrsTransform::~CrsTransform() {
  if (impl_ && impl_->transform != nullptr) proj_destroy(impl_->transform);
}

Eigen::Vector3d CrsTransform::Apply(const Eigen::Vector3d& source) const {
  PJ_COORD in = proj_coord(source.x(), source.y(), source.z(), 0);
  proj_errno_reset(impl_->transform);
  const PJ_COORD out = proj_trans(impl_->transform, PJ_FWD, in);
  if (proj_errno(impl_->transform) != 0 || !std::isfinite(out.xyz.x) || !std::isfinite(out.xyz.y)) {
    char at[120];
    std::snprintf(at, sizeof(at), "(%.10g, %.10g, %.6g)", source.x(), source.y(), source.z());
    ThrowError("coordinate transformation " + impl_->description + " failed for " + at);
  }
  double x = out.xyz.x, y = out.xyz.y;
  if (impl_->swap_output) std::swap(x, y);
  // A 2D source CRS leaves z unchanged; PROJ may return HUGE_VAL there.
  const double z = std::isfinite(out.xyz.z) ? out.xyz.z : source.z();
  return Eigen::Vector3d(x, y, z + impl_->height_offset);
}

void TransformModel(CityModel* model, const std::string& target_crs, double height_offset) {
  if (target_crs.empty()) {
    if (height_offset != 0.0) {
      for (Surface& s : model->surfaces) {
        for (auto& ring : s.rings) {
          for (Eigen::Vector3d& x : ring) x.z() += height_offset;
        }
      }
    }
    return;
  }
  if (model->crs.empty()) {
    const std::string w = model->file +
                          ": the model declares no CRS; it is used in its own coordinates, "
                          "not transformed to " +
                          target_crs;
    model->warnings.push_back(w);
    LogWarning(w);
    return;
  }
  const std::string target = NormalizeCrsName(target_crs);
  if (!IsKnownCrs(model->crs)) {
    ThrowError(model->file + ": unknown CRS '" + model->srs_name + "' (not known to PROJ)");
  }
  std::unique_ptr<CrsTransform> holder;
  try {
    holder.reset(new CrsTransform(model->crs, target, height_offset));
  } catch (const Error& e) {
    ThrowError(model->file + ": " + e.what());
  }
  const CrsTransform& transform = *holder;
  for (Surface& s : model->surfaces) {
    for (auto& ring : s.rings) {
      for (Eigen::Vector3d& x : ring) {
        try {
          x = transform.Apply(x);
        } catch (const Error& e) {
          ThrowError(model->file + ": surface '" + s.id + "': " + e.what());
        }
      }
    }
  }
  model->crs = target;
}

}  // namespace citymatch
