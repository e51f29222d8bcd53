// Renders every plotly figure of the page's data block (#omms-figures); a failure goes
// to the console (which the browser test reads) and into the figure's box. The body's
// data-plots counts the page's charts (plotly figures and inline SVG charts),
// data-rendered those drawn.
(function(){
  var figs = JSON.parse(document.getElementById('omms-figures').textContent);
  var config = {responsive: true, displaylogo: false, scrollZoom: false};
  var done = document.querySelectorAll('svg.chart').length;
  document.body.setAttribute('data-plots', String(figs.length + done));
  document.body.setAttribute('data-rendered', String(done));
  figs.forEach(function(f){
    var el = document.getElementById(f.id);
    Plotly.newPlot(el, f.data, f.layout, config).then(function(){
      done += 1;
      document.body.setAttribute('data-rendered', String(done));
    }, function(err){
      console.error('omms report: plot ' + f.id + ' failed: ' + err);
      el.textContent = 'this plot failed to render: ' + err;
    });
  });
})();
