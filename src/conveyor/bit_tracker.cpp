#include "conveyor/bit_tracker.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace picker::conveyor {

int Track::classId() const {
  return votes.empty() ? 0 : static_cast<int>(std::max_element(votes.begin(), votes.end()) - votes.begin());
}

double Track::classShare() const {
  const double all = std::accumulate(votes.begin(), votes.end(), 0.0);
  return all > 0 ? votes[static_cast<size_t>(classId())] / all : 0;
}

BitTracker::BitTracker(TrackerOptions options) : o_(options) {
  const double n = std::hypot(o_.travel_direction.x, o_.travel_direction.y);
  o_.travel_direction = n > 0 ? o_.travel_direction / n : cv::Point2d(1, 0);
}

cv::Point2d BitTracker::worldAt(const Track& t, double travel_mm) const { return t.belt_mm + o_.travel_direction * travel_mm; }

double BitTracker::alongAt(const Track& t, double travel_mm) const { return worldAt(t, travel_mm).dot(o_.travel_direction); }

const Track* BitTracker::find(int id) const {
  for (const auto& t : tracks_)
    if (t.id == id) return &t;
  return nullptr;
}

namespace {
// Belt travel below which it has stood: the encoder's jitter, not motion.
constexpr double kStoodMm = 0.5;
// A sighting `ob`, at `belt` on the belt, into its track: a running mean of where it lies (each
// sighting as good as another), its class votes, and its outline from the best oriented sighting.
void absorbSighting(Track& t, const Observation& ob, const cv::Point2d& belt, double travel_mm, int frame,
                    int confirm_hits) {
  t.belt_mm = (t.belt_mm * t.hits + belt) / (t.hits + 1);
  ++t.hits;
  t.misses = 0;
  t.last_frame = frame;
  t.seen_at_travel = travel_mm;
  if (ob.class_id >= 0 && ob.class_id < static_cast<int>(t.votes.size())) t.votes[static_cast<size_t>(ob.class_id)] += ob.score;
  if (ob.oriented && (!t.oriented || ob.score >= t.best_score)) {
    t.oriented = true;
    t.angle_deg = ob.angle_deg;
    t.heading_deg = ob.heading_deg;
    t.length_mm = ob.length_mm;
    t.width_mm = ob.width_mm;
    t.best_score = ob.score;
  } else if (!t.oriented) {
    t.angle_deg = ob.angle_deg;  // the box's: an outline for the neighbours' sake
    t.length_mm = ob.length_mm;
    t.width_mm = ob.width_mm;
  }
  t.confirmed = t.confirmed || t.hits >= confirm_hits;
}
}  // namespace

void BitTracker::update(double travel_mm, const std::vector<Observation>& observations) {
  if (frame_ == 0) first_travel_ = travel_mm;
  ++frame_;
  // Greedy nearest pairs within the gate, closest first: bits lie apart by more than their width,
  // the gate is less, so a pair is seldom contested.
  struct Pair {
    double d;
    size_t track, obs;
  };
  std::vector<Pair> pairs;
  for (size_t i = 0; i < tracks_.size(); ++i)
    for (size_t j = 0; j < observations.size(); ++j) {
      if (observations[j].clipped) continue;
      const cv::Point2d belt = observations[j].position_mm - o_.travel_direction * travel_mm;
      const double d = std::hypot(belt.x - tracks_[i].belt_mm.x, belt.y - tracks_[i].belt_mm.y);
      if (d <= o_.gate_mm) pairs.push_back({d, i, j});
    }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.d < b.d; });
  std::vector<bool> track_used(tracks_.size(), false), obs_used(observations.size(), false);
  const auto absorb = [&](Track& t, const Observation& ob) {
    absorbSighting(t, ob, ob.position_mm - o_.travel_direction * travel_mm, travel_mm, frame_, o_.confirm_hits);
  };
  for (const auto& p : pairs) {
    if (track_used[p.track] || obs_used[p.obs]) continue;
    track_used[p.track] = obs_used[p.obs] = true;
    absorb(tracks_[p.track], observations[p.obs]);
  }
  for (size_t i = 0; i < tracks_.size(); ++i) {
    if (track_used[i]) continue;
    const double along = alongAt(tracks_[i], travel_mm);
    // Near the view's ends a bit may be coming in or going out, cut off: unseen there is no miss,
    // unless the belt has not moved since it was last seen (nothing came or went).
    const bool stood = std::abs(travel_mm - tracks_[i].seen_at_travel) < kStoodMm;
    const double margin = stood ? 0 : o_.view_margin_mm;
    if (along > o_.view_from_mm + margin && along < o_.view_to_mm - margin) ++tracks_[i].misses;
  }
  tracks_.erase(std::remove_if(tracks_.begin(), tracks_.end(),
                               [&](const Track& t) {
                                 const bool drop = !t.confirmed && t.misses >= o_.max_misses;
                                 // Gone only from under a camera that kept looking at its place: on a
                                 // moving belt a bit goes on, to be counted if it passes unpicked.
                                 const bool vanish = t.confirmed && t.misses >= o_.vanish_misses &&
                                                     std::abs(travel_mm - t.seen_at_travel) < kStoodMm;
                                 dropped_ += drop;
                                 vanished_ += vanish;
                                 return drop || vanish;
                               }),
                tracks_.end());
  for (size_t j = 0; j < observations.size(); ++j) {
    if (obs_used[j] || observations[j].clipped) continue;
    // Only once the belt has carried in all that lies in view: a bit already there at the start, or
    // on a standing belt, is a bit wherever it lies.
    const bool carried_in = travel_mm - first_travel_ > o_.view_to_mm - o_.view_from_mm;
    if (carried_in && observations[j].position_mm.dot(o_.travel_direction) > o_.view_to_mm - o_.no_new_tracks_mm) continue;
    // A second sighting of a bit already tracked (two detections of it in one frame) is no new bit;
    // nor is one that has left the tracker (passed on, still in view).
    const cv::Point2d belt = observations[j].position_mm - o_.travel_direction * travel_mm;
    const auto near = [&](const cv::Point2d& at) { return std::hypot(belt.x - at.x, belt.y - at.y) <= o_.gate_mm; };
    if (std::any_of(tracks_.begin(), tracks_.end(), [&](const Track& k) { return near(k.belt_mm); }) ||
        std::any_of(gone_.begin(), gone_.end(), near))
      continue;
    Track t;
    t.id = next_id_++;
    t.votes.assign(static_cast<size_t>(std::max(1, o_.classes)), 0.0);
    t.first_frame = frame_;
    t.belt_mm = observations[j].position_mm - o_.travel_direction * travel_mm;
    absorb(t, observations[j]);
    tracks_.push_back(std::move(t));
  }
}

bool BitTracker::markPicked(int id) {
  const auto it = std::find_if(tracks_.begin(), tracks_.end(), [&](const Track& t) { return t.id == id; });
  if (it == tracks_.end()) return false;
  tracks_.erase(it);
  return true;
}

std::vector<Track> BitTracker::dropPassed(double travel_mm, double along_mm) {
  std::vector<Track> passed;
  // Those gone past the view's end can be seen no more.
  gone_.erase(std::remove_if(gone_.begin(), gone_.end(),
                             [&](const cv::Point2d& at) {
                               return (at + o_.travel_direction * travel_mm).dot(o_.travel_direction) > o_.view_to_mm + o_.gate_mm;
                             }),
              gone_.end());
  for (auto it = tracks_.begin(); it != tracks_.end();) {
    if (alongAt(*it, travel_mm) >= along_mm) {
      // A second track of a bit that has gone (split while it was cut off at the view's edge) is
      // not a second bit.
      const cv::Point2d at = it->belt_mm;
      const bool again = std::any_of(gone_.begin(), gone_.end(), [&](const cv::Point2d& g) {
        return std::hypot(at.x - g.x, at.y - g.y) <= o_.gate_mm;
      });
      gone_.push_back(at);
      if (!again) passed.push_back(*it);
      it = tracks_.erase(it);
    } else {
      ++it;
    }
  }
  return passed;
}

}  // namespace picker::conveyor
