// solve_seam: the Eq. 7–8 energy as an s–t graph, cut by dlib's min_cut
// (Boykov–Kolmogorov). The only file that includes dlib (it costs seconds to
// compile). The graph is a compact CSR of paired arcs meeting dlib's
// flow_graph interface (dlib/graph_cuts/min_cut_abstract.h); dlib's own
// directed_graph allocates per node and is several times slower here.
#include <dlib/graph_cuts.h>

#include <algorithm>

#include "pipeline/seam/seam_energy.h"

namespace facebooth {
namespace {

using namespace seam_detail;

// Undirected capacities as two opposite arcs, each the other's reverse; the
// residual of an arc is its capacity minus the flow on it.
class FlowGraph {
 public:
  using edge_type = double;
  struct Arc { unsigned long head; unsigned long reverse; };
  struct out_edge_iterator {
    unsigned long arc = 0;
    bool operator!=(const out_edge_iterator& o) const { return arc != o.arc; }
    out_edge_iterator& operator++() { ++arc; return *this; }
  };
  struct in_edge_iterator {  // the same arcs, read as flowing from the neighbour in
    unsigned long arc = 0;
    bool operator!=(const in_edge_iterator& o) const { return arc != o.arc; }
    in_edge_iterator& operator++() { ++arc; return *this; }
  };
  struct Undirected { unsigned long a, b; double capacity; };

  FlowGraph(unsigned long nodes, const std::vector<Undirected>& edges) : first_(nodes + 1, 0), labels_(nodes, 0) {
    for (const auto& e : edges) ++first_[e.a + 1], ++first_[e.b + 1];
    for (unsigned long n = 0; n < nodes; ++n) first_[n + 1] += first_[n];
    arcs_.resize(first_[nodes]);
    residual_.resize(first_[nodes]);
    std::vector<unsigned long> fill(first_.begin(), first_.end() - 1);
    for (const auto& e : edges) {
      const unsigned long x = fill[e.a]++, y = fill[e.b]++;
      arcs_[x] = {e.b, y};
      arcs_[y] = {e.a, x};
      residual_[x] = residual_[y] = e.capacity;
    }
  }

  unsigned long number_of_nodes() const { return labels_.size(); }
  out_edge_iterator out_begin(unsigned long n) const { return {first_[n]}; }
  out_edge_iterator out_end(unsigned long n) const { return {first_[n + 1]}; }
  in_edge_iterator in_begin(unsigned long n) const { return {first_[n]}; }
  in_edge_iterator in_end(unsigned long n) const { return {first_[n + 1]}; }
  unsigned long node_id(const out_edge_iterator& it) const { return arcs_[it.arc].head; }
  unsigned long node_id(const in_edge_iterator& it) const { return arcs_[it.arc].head; }
  double get_flow(const out_edge_iterator& it) const { return residual_[it.arc]; }
  double get_flow(const in_edge_iterator& it) const { return residual_[arcs_[it.arc].reverse]; }
  double get_flow(unsigned long a, unsigned long b) const { return residual_[arc(a, b)]; }
  void adjust_flow(unsigned long a, unsigned long b, double value) {
    const unsigned long x = arc(a, b);
    residual_[x] += value;
    residual_[arcs_[x].reverse] -= value;
  }
  void set_label(unsigned long n, dlib::node_label l) { labels_[n] = l; }
  dlib::node_label get_label(unsigned long n) const { return labels_[n]; }

 private:
  // The arc a → b, found from whichever end has fewer arcs: the terminals
  // touch thousands of nodes, every other node about ten.
  unsigned long arc(unsigned long a, unsigned long b) const {
    if (first_[a + 1] - first_[a] <= first_[b + 1] - first_[b]) {
      for (unsigned long x = first_[a]; x < first_[a + 1]; ++x)
        if (arcs_[x].head == b) return x;
    } else {
      for (unsigned long x = first_[b]; x < first_[b + 1]; ++x)
        if (arcs_[x].head == a) return arcs_[x].reverse;
    }
    return arcs_.size();  // unreachable: dlib asks only about neighbours
  }

  std::vector<unsigned long> first_;
  std::vector<Arc> arcs_;
  std::vector<double> residual_;
  std::vector<dlib::node_label> labels_;
};

}  // namespace

SeamLabels solve_seam(const SeamProblem& problem) {
  const Energy en = build_energy(problem);
  // Free vertex-frames are the nodes; fixed ones fold into the terminals, so
  // hard labels need no infinite capacities and the graph stays small.
  std::vector<int32_t> node(en.fixed.size(), -1);
  unsigned long free_count = 0;
  for (size_t v = 0; v < en.fixed.size(); ++v)
    if (en.fixed[v] == kFree) node[v] = static_cast<int32_t>(free_count++);
  const unsigned long source = free_count, sink = free_count + 1;

  std::vector<double> to_source(free_count, 0), to_sink(free_count, 0);
  std::vector<FlowGraph::Undirected> edges;
  edges.reserve(en.edges.size());
  for (const auto& e : en.edges) {
    if (!(e.w > 0)) continue;
    const int32_t na = node[e.a], nb = node[e.b];
    if (na >= 0 && nb >= 0) {
      edges.push_back({static_cast<unsigned long>(na), static_cast<unsigned long>(nb), e.w});
    } else if (na >= 0 || nb >= 0) {
      const int32_t n = na >= 0 ? na : nb;
      (en.fixed[na >= 0 ? e.b : e.a] == kSource ? to_source : to_sink)[n] += e.w;
    }  // both fixed: a constant of the cost, counted by cut_cost below
  }
  for (unsigned long n = 0; n < free_count; ++n) {
    if (to_source[n] > 0) edges.push_back({source, n, to_source[n]});
    if (to_sink[n] > 0) edges.push_back({n, sink, to_sink[n]});
  }

  std::vector<uint8_t> flat(en.fixed.size());
  for (size_t v = 0; v < flat.size(); ++v) flat[v] = en.fixed[v] == kSource ? 1 : 0;
  if (free_count > 0) {
    FlowGraph g(free_count + 2, edges);
    dlib::min_cut()(g, source, sink);
    // SOURCE_CUT = reachable from the source in the residual graph: the
    // smallest source side among the minimum cuts (FREE_NODE → target).
    for (size_t v = 0; v < flat.size(); ++v)
      if (node[v] >= 0) flat[v] = g.get_label(static_cast<unsigned long>(node[v])) == dlib::SOURCE_CUT ? 1 : 0;
  }
  SeamLabels out;
  out.source = unflatten(en, flat);
  out.lambda = en.lambda;
  out.cut_cost = cut_cost(en, flat);
  return out;
}

}  // namespace facebooth
