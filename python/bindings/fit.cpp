// The Python module's parameters, sensitivities and fits (gameplan.Scenario.with_parameters,
// Result.jacobian / vjp, gameplan.torch).
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "gameplan/fit/pedestrians.hpp"
#include "gameplan/fit/scenario_fit.hpp"
#include "gameplan/fit/sensitivity.hpp"
#include "gameplan/io/observations.hpp"
#include "gameplan/io/parameters.hpp"

namespace py = pybind11;
using namespace gameplan;

namespace {

py::dict fit_dict(const FitResult& r, const std::vector<std::vector<std::string>>& groups) {
  py::dict out;
  py::list params;
  for (size_t p = 0; p < r.parameters.size(); ++p) {
    const FitParameter& fp = r.parameters[p];
    py::dict d;
    d["name"] = fp.name;
    d["value"] = fp.value;
    d["stderr"] = fp.standard_error;
    d["identifiable"] = fp.identifiable;
    d["at_bound"] = fp.at_bound;
    d["shared_by"] = groups[p];
    params.append(d);
  }
  out["parameters"] = params;
  out["status"] = to_string(r.status);
  out["message"] = r.message;
  out["warning"] = r.warning;
  out["residual"] = r.rms;
  out["initial_residual"] = r.initial_rms;
  out["kkt_residual"] = r.kkt_rms;
  out["started_from_residual"] = r.started_from_residual;
  out["iterations"] = r.iterations;
  out["solves"] = r.solves;
  out["dropped_cases"] = r.dropped_cases;
  out["time_ms"] = r.time_ms;
  return out;
}

py::dict scores_dict(const PredictionScores& s) {
  py::dict d;
  d["windows"] = s.windows;
  d["pedestrians"] = s.pedestrians;
  d["ade"] = s.ade;
  d["fde"] = s.fde;
  return d;
}

FitMethod fit_method(const std::string& name) {
  if (name == "likelihood") return FitMethod::Likelihood;
  if (name == "residual") return FitMethod::Residual;
  throw ScenarioError("method '" + name + "': the methods are 'likelihood' and 'residual'");
}

std::vector<Tracks> load_all(const std::vector<std::string>& files) {
  std::vector<Tracks> scenes;
  for (const auto& f : files) scenes.push_back(load_eth_ucy(f));
  return scenes;
}

}  // namespace

void bind_fit(py::module_& m) {
  m.def("parameter_values",
        [](const std::string& text, const std::string& source, const std::vector<std::string>& paths) {
          const ScenarioDocument doc(text, source);
          std::vector<double> out;
          for (const auto& p : paths) out.push_back(doc.get(p));
          return out;
        },
        py::arg("text"), py::arg("source"), py::arg("paths"));
  m.def("with_parameters",
        [](const std::string& text, const std::string& source, const std::vector<std::string>& paths,
           const std::vector<double>& values) {
          if (paths.size() != values.size()) throw ScenarioError(source + ": as many values as paths are needed");
          ScenarioDocument doc(text, source);
          for (size_t p = 0; p < paths.size(); ++p) doc.set(paths[p], values[p]);
          (void)doc.scenario();  // the values must make a scenario
          return doc.text();
        },
        py::arg("text"), py::arg("source"), py::arg("paths"), py::arg("values"));
  py::class_<EquilibriumSensitivity>(m, "Sensitivity")
      .def(py::init([](const std::string& text, const std::string& source, const std::vector<std::string>& paths,
                       const Mat& X, const Mat& U) {
             const ScenarioDocument doc(text, source);
             ParameterizedGame family = parameterized_game(doc, paths);
             py::gil_scoped_release unlocked;
             return EquilibriumSensitivity(family, Trajectory{X, U});
           }),
           py::arg("text"), py::arg("source"), py::arg("paths"), py::arg("states"), py::arg("controls"))
      .def_property_readonly("names", &EquilibriumSensitivity::names)
      .def("derivative",
           [](const EquilibriumSensitivity& s, int p) {
             const TrajectoryDerivative d = s.derivative(p);
             return py::make_tuple(d.dX, d.dU);
           },
           py::arg("parameter"))
      .def("vjp", &EquilibriumSensitivity::vjp, py::arg("states"), py::arg("controls"))
      .def_property_readonly("weakly_active",
                             [](const EquilibriumSensitivity& s) {
                               py::list out;
                               for (const WeakRow& w : s.weakly_active()) {
                                 py::dict d;
                                 d["constraint"] = w.constraint;
                                 d["step"] = w.step;
                                 d["row"] = w.row;
                                 d["slack"] = w.slack;
                                 d["multiplier"] = w.multiplier;
                                 out.append(d);
                               }
                               return out;
                             })
      .def_property_readonly("stats", [](const EquilibriumSensitivity& s) {
        const SensitivityStats& st = s.stats();
        py::dict d;
        d["unknowns"] = st.unknowns;
        d["active_rows"] = st.active_rows;
        d["kkt_residual"] = st.kkt_residual;
        d["feasibility"] = st.feasibility;
        d["build_ms"] = st.build_ms;
        d["factor_ms"] = st.factor_ms;
        d["linear_solve"] = st.linear_solve;
        return d;
      });
  m.def("fit",
        [](const std::string& text, const std::string& source, const std::string& csv, const std::string& csv_source,
           const std::vector<std::string>& paths, double noise, int max_iterations, const std::string& method) {
          const ScenarioDocument doc(text, source);
          const std::vector<Observation> obs = read_observations_csv(csv, csv_source, doc.scenario().game);
          FitOptions options;
          options.max_iterations = max_iterations;
          options.method = fit_method(method);
          ScenarioFit f;
          {
            py::gil_scoped_release unlocked;
            f = fit_scenario(doc, obs, {paths, noise}, options);
          }
          py::dict out = fit_dict(f.result, f.groups);
          out["fitted_text"] = f.fitted_text;
          out["observations"] = obs.size();
          return out;
        },
        py::arg("text"), py::arg("source"), py::arg("csv"), py::arg("csv_source"), py::arg("paths"), py::arg("noise"),
        py::arg("max_iterations"), py::arg("method"));
  m.def("fit_tracks",
        [](const std::vector<std::string>& files, const std::string& model_text, const std::string& model_source,
           const std::vector<std::string>& paths, int max_windows, int max_iterations, const std::string& method) {
          const std::vector<Tracks> scenes = load_all(files);
          const NumberDocument model(model_text.empty() ? default_pedestrian_model_text() : model_text, model_source);
          const std::vector<std::string> fitted = paths.empty() ? model_fit_paths(model.text(), model.source()) : paths;
          TrackFitOptions o;
          o.max_windows = max_windows;
          o.fit.max_iterations = max_iterations;
          o.fit.method = fit_method(method);
          FitResult r;
          {
            py::gil_scoped_release unlocked;
            r = fit_pedestrian_model(model, fitted, scenes, o);
          }
          NumberDocument out_doc = model;
          std::vector<std::vector<std::string>> groups;
          for (size_t p = 0; p < fitted.size(); ++p) {
            out_doc.set(fitted[p], r.values(static_cast<Eigen::Index>(p)));
            groups.push_back({fitted[p]});
          }
          py::dict out = fit_dict(r, groups);
          out["fitted_text"] = out_doc.text();
          return out;
        },
        py::arg("files"), py::arg("model_text"), py::arg("model_source"), py::arg("paths"), py::arg("max_windows"),
        py::arg("max_iterations"), py::arg("method"));
  m.def("predict_tracks",
        [](const std::vector<std::string>& files, const std::string& model_text, const std::string& model_source,
           int observe, int predict, int stride) {
          const std::vector<Tracks> scenes = load_all(files);
          const PedestrianModel model =
              parse_pedestrian_model(model_text.empty() ? default_pedestrian_model_text() : model_text, model_source);
          PredictOptions o;
          o.observe = observe;
          o.predict = predict;
          o.stride = stride;
          PredictionReport r;
          {
            py::gil_scoped_release unlocked;
            r = predict_tracks(model, scenes, o);
          }
          py::dict out, baselines, interacting, cv, sf;
          out["equilibrium"] = scores_dict(r.model);
          out["interacting"] = scores_dict(r.model_interacting);
          cv["all"] = scores_dict(r.constant_velocity);
          cv["interacting"] = scores_dict(r.constant_velocity_interacting);
          sf["all"] = scores_dict(r.social_force);
          sf["interacting"] = scores_dict(r.social_force_interacting);
          out["constant_velocity"] = cv;
          out["social_force"] = sf;
          out["failed"] = r.failed;
          out["window_ms"] = r.window_ms;
          py::dict ex;
          ex["scene"] = r.example.scene;
          ex["observed"] = r.example.observed;
          ex["predicted"] = r.example.predicted;
          ex["constant_velocity"] = r.example.constant_velocity;
          ex["truth"] = r.example.truth;
          out["example"] = ex;
          return out;
        },
        py::arg("files"), py::arg("model_text"), py::arg("model_source"), py::arg("observe"), py::arg("predict"),
        py::arg("stride"));
  m.def("refine",
        [](const std::string& text, const std::string& source, const Mat& X, const Mat& U, int iterations) {
          const Game g = parse_scenario(text, source).game;
          Trajectory t;
          {
            py::gil_scoped_release unlocked;
            t = refine_equilibrium(g, Trajectory{X, U}, iterations);
          }
          return py::make_tuple(t.X, t.U);
        },
        py::arg("text"), py::arg("source"), py::arg("states"), py::arg("controls"), py::arg("iterations"));
}
