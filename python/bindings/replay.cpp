// The Python module's planning among recorded people (gameplan.mpc(scene, episodes=...)) and
// the replayed world steppable from a user's own loop (gameplan.ReplayWorld).
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>

#include "gameplan/io/scenario.hpp"
#include "gameplan/mpc/replay.hpp"

namespace py = pybind11;
using namespace gameplan;

namespace {

py::object finite_or_none(double v) { return std::isfinite(v) ? py::object(py::float_(v)) : py::object(py::none()); }

py::dict episode_dict(const ReplayEpisode& e) {
  const EpisodeScores& s = e.scores;
  py::dict d;
  d["start_frame"] = e.draw.start_frame;
  d["start"] = Vec(e.draw.start);
  d["goal"] = Vec(e.draw.goal);
  d["success"] = s.success;
  d["reached_goal"] = s.reached_goal;
  d["collisions"] = s.collisions;
  d["collisions_on_appearance"] = s.collisions_on_appearance;
  d["min_distance"] = finite_or_none(s.min_distance);
  d["time_to_goal"] = finite_or_none(s.time_to_goal);
  d["path_length"] = s.path_length;
  d["path_irregularity"] = s.path_irregularity;
  d["jerk"] = s.jerk;
  d["steps"] = e.steps;
  d["flagged_steps"] = e.flagged;
  d["flagged_causes"] = e.flagged_causes;
  d["max_rod_error"] = e.max_rod_error;
  d["step_time_ms"] = e.step_ms;
  d["robot_positions"] = Mat(e.robot_positions.transpose());  // one row per step
  return d;
}

}  // namespace

void bind_replay(py::module_& m) {
  m.def("replay_episodes",
        [](const Scenario& sc, int episodes, unsigned seed, std::optional<int> steps, std::optional<double> budget) {
          if (!sc.mpc.replay)
            throw ScenarioError(sc.source + ": episodes plan among recorded people: the scenario's mpc.people must be "
                                "{replay: {file: ...}}");
          ReplayRunOptions o = replay_run_options(sc);
          if (steps) o.max_steps = *steps;
          if (budget) o.planner.time_budget_ms = o.planner.ipopt_time_budget_ms = *budget;
          const Tracks tracks = load_eth_ucy(sc.mpc.replay->path);
          const int first = sc.mpc.replay->start_frame >= 0 ? sc.mpc.replay->start_frame : tracks.frames.front();
          const std::vector<EpisodeDraw> draws = draw_episodes(tracks, episodes, seed, o.max_steps * sc.game.dt, first);
          std::vector<ReplayEpisode> out;
          {
            py::gil_scoped_release unlocked;
            for (const EpisodeDraw& d : draws) out.push_back(run_replay_episode(sc.game, tracks, d, o));
          }
          py::list list;
          for (const auto& e : out) list.append(episode_dict(e));
          return list;
        },
        py::arg("scenario"), py::arg("episodes"), py::arg("seed"), py::arg("steps"), py::arg("time_budget_ms"));
  py::class_<ReplayWorld>(m, "ReplayWorld")
      .def(py::init([](const std::string& path, std::optional<int> start_frame) {
             const Tracks t = load_eth_ucy(path);
             return ReplayWorld(t, start_frame ? *start_frame : t.frames.front());
           }),
           py::arg("path"), py::arg("start_frame"))
      .def("at",
           [](const ReplayWorld& w, double t) {
             py::dict out;
             for (const auto& p : w.at(t)) out[py::int_(p.id)] = py::make_tuple(Vec(p.position), Vec(p.velocity));
             return out;
           },
           py::arg("t"))
      .def_property_readonly("duration", &ReplayWorld::duration)
      .def_property_readonly("walkable_box", [](const ReplayWorld& w) {
        return py::make_tuple(Vec(w.walkable_box().min()), Vec(w.walkable_box().max()));
      });
}
