// Every page's download menu (and so each notebook's download button) leads to the
// "Rerun this book" page, whose source archive reruns the whole book offline.
document.addEventListener("DOMContentLoaded", function () {
  var root = document.documentElement.dataset.content_root || "";
  var menus = document.querySelectorAll(".dropdown-download-buttons .dropdown-menu");
  menus.forEach(function (menu) {
    var li = document.createElement("li");
    var a = document.createElement("a");
    a.href = root + "book/rerun.html";
    a.className = "btn btn-sm dropdown-item";
    a.title = "Source archive of this book, and how to rerun it";
    a.textContent = "Rerun this book (source archive)";
    li.appendChild(a);
    menu.insertBefore(li, menu.firstChild);
  });
});
